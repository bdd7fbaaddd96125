"""The spec parts shared by effects, force profiles and trunk disturbances
(platform_sim.specs): each fault is refused in the same words by every kind of spec."""

import pytest

from platform_sim import effects, force_profiles
from platform_sim.errors import InputError
from platform_sim.specs import parse_values, read_columns
from platform_sim.stabilize import disturbances

# One spec of each kind whose first key is `a` stands for (level, amp, amp_deg).
KINDS = {
    "effect": (lambda body: effects.parse_effect(f"coulomb_friction@column_pivot:{body}"), "level"),
    "force profile": (lambda body: force_profiles.parse(f"step:{body},at=0", hold=1e-3), "level"),
    "disturbance": (lambda body: disturbances.parse(f"pitch_sine:{body},freq_hz=2", 1.0), "amp_deg"),
}
FAULTS = [
    ("{k}=x", "value of {k} is not a number: 'x'"),
    ("{k}=", "{k} needs a value"),
    ("{k}=nan", "{k} must be finite, got nan"),
    ("{k}=inf", "{k} must be finite, got inf"),
    ("{k}=1,{k}=2", "{k} given twice"),
]


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("body, message", FAULTS)
def test_every_spec_refuses_a_fault_in_the_same_words(kind, body, message):
    parse, key = KINDS[kind]
    with pytest.raises(InputError) as err:
        parse(body.format(k=key))
    text = str(err.value)
    assert text.endswith(message.format(k=key)) and "\n" not in text


def test_values_keep_their_order_and_spaces_are_ignored():
    assert list(parse_values(" b = 2 ,, a=1e-3 ", ["a", "b"]).items()) == [("b", 2.0), ("a", 1e-3)]


@pytest.mark.parametrize("body, message", [
    ("c=1", "unknown key 'c' (known: a, b)"),
    ("a", "'a' is not key=value"),
    ("=1", "'=1' is not key=value"),
])
def test_bad_items(body, message):
    with pytest.raises(InputError, match=f"^{message}$".replace("(", r"\(").replace(")", r"\)")):
        parse_values(body, ["a", "b"])


@pytest.mark.parametrize("content, message", [
    ("# a comment\nt,f\n0,1\n0.5,2\n", None),
    ("t,f,extra\n0,1,x\n0.5,2,y\n", None),  # other columns are not read
    ("", "empty table file (needs a header line with t, f)"),
    ("t\n0\n", ":1: missing column 'f' (the header has: t)"),
    ("t,f\n", "no data rows after the header"),
    ("t,f\n0,1\n0.5\n", ":3: 1 cells, the header has 2"),
    ("t,f\n0,1\n0.5,one\n", ":3: column f: 'one' is not a number"),
    ("t,f\n0,1\n0.5,inf\n", ":3: column f: inf is not finite"),
    ("t,f\n0,1\n0,2\n", ":3: column t: time not strictly increasing (0 after 0)"),
    ("t,f\n0.1,1\n0.5,2\n", ":2: column t: time must start at 0, got 0.1 s"),
])
def test_read_columns(tmp_path, content, message):
    path = tmp_path / "table.csv"
    path.write_text(content)
    if message is None:
        cols = read_columns(path, ("t", "f"), t_from_zero=True)
        assert list(cols) == ["t", "f"] and cols["t"].tolist() == [0.0, 0.5] and cols["f"].tolist() == [1.0, 2.0]
        return
    with pytest.raises(InputError) as err:
        read_columns(path, ("t", "f"), t_from_zero=True)
    assert str(err.value).startswith(str(path)) and str(err.value).endswith(message)


def test_read_columns_names_a_file_it_cannot_read(tmp_path):
    with pytest.raises(InputError, match="cannot read: no such table file"):
        read_columns(tmp_path / "missing.csv", ("t",))
    with pytest.raises(InputError, match="is a folder, not a table file"):
        read_columns(tmp_path, ("t",))
