"""parse_config builds each schema's base layer once: overrides never leak into it, and an edited file is re-read."""

import dataclasses

import pytest

from hrlfd.config import parse_config
from hrlfd.errors import HrlfdError
from hrlfd.registry import build_config


@dataclasses.dataclass
class Small:
    a: int = 1
    b: str = "x"


def test_overrides_do_not_leak_into_the_next_parse():
    assert build_config("maze", ["k=7", "seed=3"]).k == 7
    again = build_config("maze", [])
    assert (again.k, again.seed) == (build_config("maze", {}).k, 0)
    assert again.k != 7
    with pytest.raises(HrlfdError, match="k must be"):
        build_config("maze", ["k=0"])
    assert build_config("maze", []).k == again.k  # a refused parse leaves nothing behind


def test_an_edited_base_file_is_read_again(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text("a: 2\n")
    assert parse_config(Small, ["b=y"], base=path) == Small(a=2, b="y")
    path.write_text("a: 30\nb: z\n")  # another size: a new stamp even within the file system's mtime step
    assert parse_config(Small, [], base=path) == Small(a=30, b="z")
    assert parse_config(Small, ["a=4"]) == Small(a=4, b="x")  # no file: the schema's defaults
