"""The one grammar of structured variable names (:mod:`modelbase.names`): parsing, formatting,
spans and runs as the master's messages give them."""
from modelbase.names import (base_name, element_name, element_names, indexed_elements, is_element, parse_name, runs, span,
                             split_index)


def test_parse_and_format_are_inverse():
    for name, parsed in (("r[2,3]", ("r", (2, 3))), ("inertia[1,2,2]", ("inertia", (1, 2, 2))),
                         ("mass[5]", ("mass", (5,))), ("rw_count", ("rw_count", ()))):
        assert parse_name(name) == parsed and element_name(*parsed) == name
    assert split_index("inertia[1,2,2]") == ("inertia", "[1,2,2]") and split_index("mass") == ("mass", "")
    assert element_name("r", ("j", "k")) == "r[j,k]"   # a table's label of the whole array


def test_names_outside_the_grammar_are_scalars():
    for name in ("a[x]", "a[1][2]", "a[]", "a[1,,2]", "der(x)", "a.b[1].c"):
        assert parse_name(name) == (name, ()) and base_name(name) == name and split_index(name) == (name, "")
    assert is_element("r[1,2]", "r") and not is_element("r", "r") and not is_element("rr[1]", "r")


def test_elements_in_fmi_order():
    assert element_names("r", (2, 3)) == ["r[1,1]", "r[1,2]", "r[1,3]", "r[2,1]", "r[2,2]", "r[2,3]"]
    assert element_names("mass", ()) == ["mass"]
    indexed = list(indexed_elements("inertia", (2, 3, 3)))
    assert [name for _, name in indexed] == element_names("inertia", (2, 3, 3))
    assert indexed[0] == ((0, 0, 0), "inertia[1,1,1]") and indexed[-1] == ((1, 2, 2), "inertia[2,3,3]")


def test_spans_and_runs_as_the_messages_give_them():
    assert span(["mu_dc[1,1]", "mu_dc[1,2]", "mu_dc[5,3]"]) == "mu_dc[1,1]..[5,3]" and span(["h[2,1]"]) == "h[2,1]"
    inputs = element_names("mu_dc", (2, 2)) + ["status"] + element_names("hdot_cmd", (2, 2))
    assert runs(inputs, ["mu_dc[1,1]", "mu_dc[1,2]", "mu_dc[2,1]", "hdot_cmd[2,1]", "hdot_cmd[2,2]", "status"]) == \
        ["mu_dc[1,1]..[2,1]", "status", "hdot_cmd[2,1]..[2,2]"]
    assert runs(inputs, ["mu_dc[1,1]", "mu_dc[2,2]"]) == ["mu_dc[1,1]", "mu_dc[2,2]"]   # not consecutive: two runs
