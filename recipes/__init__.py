"""Task recipes (shipped inside the wheel as ``hrlfd.recipes``)."""
