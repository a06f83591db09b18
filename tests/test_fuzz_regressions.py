"""The crashes fuzzing found, each as an explicit case with the exact error now given.

Every input here is also a file of ``tests/fuzz_corpus/<target>/``, replayed through its
target by ``test_fuzz_corpus.py``; these cases pin the message, file, line and column.
See docs/RELIABILITY.md ("Fuzzing: found and fixed").
"""

from __future__ import annotations

import pytest

from labbot_core.config import load_config
from labbot_core.errors import ConfigError, InputError, MapError
from labbot_core.planning.mapfile import parse_map
from labbot_core.script.parser import parse_script
from labbot_core.script.sequence import load_sequence, parse_sequence
from labbot_core.script.transforms import parse_transforms
from labbot_core.statemachine.tables import parse_attributes, parse_functions
from labbot_core.tomlsource import parse_toml
from labbot_core.vision.colours import parse_colours
from labbot_core.vision.errors import VisionFileError
from labbot_core.vision.models import model_from_regions

#: characters str.splitlines() breaks lines at, besides \n and \r
SEPARATORS = ["\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029"]


# -- line numbers: only \n ends a line (found by atheris: \x1e in a script) -----------

@pytest.mark.parametrize("sep", SEPARATORS)
def test_script_line_numbers_count_newlines_only(sep):
    script, problems = parse_script(f"open # a{sep}b\nbogus\nclose\n", "s.seq")
    assert [(st.command, st.line) for st in script.statements] == [("open", 1), ("close", 3)]
    assert [(p.line, p.column) for p in problems] == [(2, 1)]
    assert "unknown command 'bogus'" in problems[0].message


@pytest.mark.parametrize("sep", SEPARATORS)
def test_transform_line_numbers_count_newlines_only(sep):
    found, problems = parse_transforms(f"# x{sep}y\nA 0 0 1\nB 0 0\n", "t.trsf")
    assert found["A"].line == 2
    assert [(p.line, p.message) for p in problems] == [
        (3, "transform B: expected 3 or 6 coordinates (x y z [rx ry rz]), got 2")]


@pytest.mark.parametrize("sep", SEPARATORS)
def test_table_line_numbers_count_newlines_only(sep):
    attrs, problems = parse_attributes(
        f"# attribute class{sep} initial values\nholding safety false false charger\n"
        "tube reasonability yes yes\n", "a.txt")
    assert attrs["holding"].line == 2
    assert [(p.line, p.column) for p in problems] == [(3, 27)]
    assert problems[0].message == ("expected: attribute class initial value value [value...], "
                                   "got 4 words")
    _rules, problems = parse_functions(f"# f{sep}\nF REQUIRES holding=maybe\n", "f.txt", attrs)
    assert [(p.line, p.message) for p in problems] == [
        (2, "F: 'maybe' is not a value of holding (false, charger)")]


@pytest.mark.parametrize("sep", SEPARATORS)
def test_sequence_line_numbers_count_newlines_only(sep):
    with pytest.raises(InputError) as err:
        parse_sequence(f"# a{sep}b\nUnparkCharger\nwait\n", "sequence.txt")
    assert [(p.line, p.message) for p in err.value.problems] == [
        (3, "expected 'wait DEVICE [SECONDS]'")]


@pytest.mark.parametrize("sep", ["\x85", "\u2028", "\u2029"])   # allowed in TOML comments
def test_toml_line_numbers_count_newlines_only(sep):
    src = parse_toml(f'a = 1\n# note{sep}more\n[t]\nb = "x{sep}y"\nc = 2\n', "f.toml")
    assert (src.line("a"), src.line("t"), src.line("t", "b"), src.line("t", "c")) == (1, 3, 4, 5)
    with pytest.raises(MapError) as err:
        parse_map(f"[lab]\nrobot_radius = 0.4\n# {sep}\nbogus = 1\n", "lab.toml")
    assert (4, "unknown key 'bogus' in [lab] (expected: arc_sides, name, robot_radius)") in [
        (p.line, p.message) for p in err.value.problems]


# -- the sequence file ------------------------------------------------------------------

def test_a_sequence_file_that_is_not_utf8_is_a_problem_not_a_traceback(tmp_path):
    (tmp_path / "sequence.txt").write_bytes(b"UnparkCharger # caf\xe9\n")
    with pytest.raises(InputError) as err:
        load_sequence(tmp_path)
    (p,) = err.value.problems
    assert (p.file, p.line) == (str(tmp_path / "sequence.txt"), None)
    assert p.message == "not UTF-8 text (invalid continuation byte)"


@pytest.mark.parametrize("seconds", ["inf", "1e999", "-inf", "nan"])
def test_a_wait_must_be_finite(seconds):
    with pytest.raises(InputError) as err:
        parse_sequence(f"UnparkCharger\nwait sampler {seconds}\n", "sequence.txt")
    assert [(p.line, p.column, p.message) for p in err.value.problems] == [
        (2, 14, f"expected seconds (a finite number >= 0), got '{seconds}'")]


# -- numbers of scripts and transforms ----------------------------------------------

def test_a_transform_coordinate_too_large_for_a_number_is_a_problem():
    # was: ValueError "math domain error" from the rotation of an infinite angle
    found, problems = parse_transforms("GRASP 0 0 1e999\nUP 0 0 0.1 0 1e999 0\nOK 0 0 1\n",
                                       "t.trsf")
    assert list(found) == ["OK"]
    assert [(p.line, p.column, p.message) for p in problems] == [
        (1, 11, "transform GRASP: expected a coordinate x, y or z, got 1e999 (too large for a "
                "number)"),
        (2, 14, "transform UP: expected a rotation rx, ry or rz, got 1e999 (too large for a "
                "number)")]


def test_script_numbers_too_large_are_problems():
    _script, problems = parse_script("pushspeed 1e999\nmobile forward -1e400mm\n", "s.seq")
    assert [(p.line, p.column, p.message) for p in problems] == [
        (1, 11, "pushspeed: expected a speed scale (a number such as 0.5), got 1e999 (too large "
                "for a number)"),
        (2, 16, "mobile forward: expected a distance in metres (may be negative), got -1e400mm "
                "(too large for a number)")]


# -- configuration: file names the OS refuses ---------------------------------------

@pytest.mark.parametrize("name, why", [("map\\u0000.toml", "embedded null byte"),
                                       ("m" * 300 + ".toml", "File name too long")])
def test_a_file_name_the_os_refuses_is_a_config_problem(tmp_path, name, why):
    path = tmp_path / "robot.toml"
    path.write_text(f'# robot\n[robot]\nmap = "{name}"\n')
    with pytest.raises(ConfigError) as err:
        load_config(path)
    (p,) = err.value.problems
    assert (p.file, p.line) == (str(path), 3)
    assert p.message.startswith("robot.map: not a usable file name ")
    assert why in p.message


# -- maps: coordinates beyond any lab ----------------------------------------------

def test_map_coordinates_beyond_10_km_are_refused_without_overflow():
    # was: RuntimeWarning "overflow encountered in unary_union" (an error under pytest)
    text = ("[lab]\nrobot_radius = 0.4\n[room]\n"
            "outline = [[0, 0], [1e300, 0], [1e300, 1e300], [0, 1e300]]\n"
            "[[reflector]]\nname = 'R'\nposition = [2e4, 0]\nsigma = 0.01\n"
            "[[station]]\nname = 'sampler'\npose = [0, -10001, 0]\n")
    with pytest.raises(MapError) as err:
        parse_map(text, "lab.toml")
    assert [(p.line, p.message) for p in err.value.problems] == [
        (4, "room outline: point 2: coordinates must be within +-10000 m, got [1e+300, 0]"),
        (4, "room outline: point 3: coordinates must be within +-10000 m, got [1e+300, 1e+300]"),
        (4, "room outline: point 4: coordinates must be within +-10000 m, got [0, 1e+300]"),
        (7, "reflector R position: coordinates must be within +-10000 m, got [20000.0, 0]"),
        (11, "station sampler pose: coordinates must be within +-10000 m, got [0, -10001]"),
    ]


# -- vision names: "$" let a trailing newline through --------------------------------

def test_a_colour_name_with_a_trailing_newline_is_refused():
    src = parse_toml('[colour."red\\n"]\nhue = 104.0\nf = 2.0\n', "colours.toml")
    with pytest.raises(VisionFileError) as err:
        parse_colours(src)
    assert [(p.line, p.message) for p in err.value.problems] == [
        (1, "colour name 'red\n': expected lower-case letters, digits and _")]


def test_a_device_name_with_a_trailing_newline_is_refused():
    with pytest.raises(InputError, match="device name 'centrifuge\n': expected lower-case"):
        model_from_regions("centrifuge\n", [])


# -- TOML lines: an escaped quoted key is the key tomllib sees (found by hypothesis) -----

def test_an_escaped_quoted_key_is_reported_on_its_own_line():
    src = parse_toml('[colour."a"]\nhue = 1.0\nf = 2.0\n[colour."\\u001f"]\nhue = 1.0\n',
                     "colours.toml")
    assert src.line("colour", "\x1f") == 4 and src.line("colour", "\x1f", "hue") == 5
    with pytest.raises(VisionFileError) as err:
        parse_colours(src)
    assert [(p.line, p.message) for p in err.value.problems] == [
        (4, "colour name '\x1f': expected lower-case letters, digits and _")]
