"""The mutation harness of `make mutate` (benchmarks/mutation.py) finds every number of
constants.py, edits exactly one, and tells a killed mutant from a surviving one."""

import ast
import importlib.util
import math

import pytest
from conftest import REPO_ROOT

spec = importlib.util.spec_from_file_location("mutation", REPO_ROOT / "benchmarks/mutation.py")
mutation = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mutation)

CONSTANTS = (REPO_ROOT / "cobra_drake/constants.py").read_text()


def test_every_module_level_number_of_constants_py_gets_one_mutant():
    mutants = mutation.constant_mutants(CONSTANTS)
    names = {m["name"] for m in mutants}
    # the paper's inertia table: three numbers per module, each its own mutant
    assert {f"BODY_INERTIA[{k}]" for k in range(3)} <= names
    assert "FIRST_JOINT_IS_YAW" in names and "MODULE_MASS" in names
    for m in mutants:
        mutated = mutation.apply_mutant(CONSTANTS, m)
        changed = [
            (a, b)
            for a, b in zip(CONSTANTS.splitlines(), mutated.splitlines(), strict=True)
            if a != b
        ]
        assert len(changed) == 1, m  # one line, and within it the one literal
        old = ast.literal_eval(m["old"])
        new = ast.literal_eval(m["new"])
        if isinstance(old, bool):
            assert new is (not old)
        elif isinstance(old, int):
            assert new == old + 1
        else:
            assert new == pytest.approx(1.1 * old) and not math.isclose(new, old)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    path = tmp_path_factory.mktemp("mutate")
    mutation.copy_repo(path)
    return path


def test_a_changed_inertia_is_killed_and_an_unchanged_file_survives(workdir):
    """The issue's planted bug (body module Izz +10 %, SDF regenerated) is caught by the
    model tests against the paper's table; a mutant that changes nothing survives them."""
    izz = next(m for m in mutation.constant_mutants(CONSTANTS) if m["name"] == "BODY_INERTIA[2]")
    tests = ["tests/test_model.py"]
    killed = mutation.run_constant_mutant(workdir, CONSTANTS, izz, 600, tests)
    assert killed["status"] == "killed"
    same = {**izz, "new": izz["old"]}
    assert mutation.run_constant_mutant(workdir, CONSTANTS, same, 600, tests)["status"] == (
        "survived"
    )
    # the copy is restored after each mutant
    assert (workdir / "cobra_drake/constants.py").read_text() == CONSTANTS


def test_text_only_mutants_are_told_from_those_that_change_code():
    assert mutation.text_only(
        '-    raise ConfigError("spin: bad")\n+    raise ConfigError("XXspin: badXX")'
    )
    # a string in a comparison picks a branch: it can change a result
    assert not mutation.text_only("-    if lever == 'com':\n+    if lever == 'XXcomXX':")
    assert not mutation.text_only("-    up = -(a + b) / 2\n+    up = -(a + b) * 2")
    assert not mutation.text_only('-    x = f("a", 1)\n+    x = f("a", 2)')
    # " in " inside the message, or a comprehension's `for x in`, is not a comparison
    assert mutation.text_only(
        '-    raise ValueError("f: not in its discrete form")\n'
        '+    raise ValueError("XXf: not in its discrete formXX")'
    )
    assert mutation.text_only(
        '-    "com_chars": max(len(str(x)) for x in com),\n'
        '+    "COM_CHARS": max(len(str(x)) for x in com),'
    )
    # but membership in a string, or iterating over one, can change a result
    assert not mutation.text_only("-    if c in 'xyz':\n+    if c in 'XXxyzXX':")
    assert not mutation.text_only('-    for c in "xyz":\n+    for c in "XXxyzXX":')
    assert not mutation.text_only(
        '-    for i, name in enumerate(("qw", "qx")):\n'
        '+    for i, name in enumerate(("XXqwXX", "qx")):'
    )
    assert not mutation.text_only(
        '-    n = sum(1 for c in s if c in "ab")\n+    n = sum(1 for c in s if c in "XXabXX")'
    )


def test_equivalents_are_accepted_by_name_or_by_a_rule_for_their_function_and_change():
    rules = [
        {
            "mutants": "cobra_drake.analysis.energy.x__drake_variables__mutmut_*",
            "change": r'^\s*for i, name in enumerate\(\("[^"]*"(, "[^"]*")*\)\):$',
            "reason": "display names",
        }
    ]
    name = "cobra_drake.analysis.energy.x__drake_variables__mutmut_15"
    rename = (
        '-    for i, name in enumerate(("qw", "qx")):\n'
        '+    for i, name in enumerate(("XXqwXX", "qx")):'
    )
    assert mutation.accepted_reason(name, rename, {}, rules) == "display names"
    # the same change in another function, or another change in that function: not accepted
    other = "cobra_drake.analysis.energy.x_generate_chain__mutmut_3"
    assert mutation.accepted_reason(other, rename, {}, rules) is None
    reorder = (
        '-    for i, name in enumerate(("qw", "qx")):\n+    for i, name in enumerate(("qx",)):'
    )
    assert mutation.accepted_reason(name, reorder + "\n+    x = 1", {}, rules) is None
    assert mutation.accepted_reason(name, "", {name: "by name"}, rules) == "by name"
    assert mutation.accepted_reason(name, "", {}, rules) is None


def test_a_rerun_takes_the_open_survivors_and_keeps_every_other_verdict():
    """--rerun-open: the open mutants are the code survivors neither text-only nor
    accepted; after the rerun they have their new verdicts, the others their old ones
    (mutmut resets those of functions whose tests changed), new mutants their own."""
    results = {
        "survivors": [
            {"module": "m.py", "name": "m.x_f__mutmut_1", "diff": "-    a = b + 1\n+    a = b - 1"},
            {
                "module": "m.py",
                "name": "m.x_f__mutmut_2",
                "diff": '-    raise E("x")\n+    raise E("XXxXX")',
            },
            {"module": "m.py", "name": "m.x_f__mutmut_3", "diff": "-    c = 2\n+    c = 3"},
            {"module": "cobra_drake/constants.py", "name": "G", "diff": "-9.81\n+10.791"},
        ]
    }
    accepted = {"m.x_f__mutmut_3": "an unread value"}
    assert mutation.open_survivors(results, accepted, []) == ["m.x_f__mutmut_1"]
    before = [
        {"module": "m.py", "name": "m.x_f__mutmut_1", "status": "survived"},
        {"module": "m.py", "name": "m.x_f__mutmut_4", "status": "killed"},
    ]
    after = [
        {"module": "m.py", "name": "m.x_f__mutmut_1", "status": "killed"},
        {"module": "m.py", "name": "m.x_f__mutmut_4", "status": "not checked"},
        {"module": "m.py", "name": "m.x_f__mutmut_5", "status": "survived"},
    ]
    merged = mutation.merged_rows(before, after, {"m.x_f__mutmut_1"})
    assert [r["status"] for r in merged] == ["killed", "killed", "survived"]
    # a mutant without tests before that a changed test now covers is run, not kept
    before.append({"module": "m.py", "name": "m.x_g__mutmut_1", "status": "no tests"})
    after.append({"module": "m.py", "name": "m.x_g__mutmut_1", "status": "not checked"})
    assert mutation.newly_covered(before, after) == ["m.x_g__mutmut_1"]


def _last_report(results: dict) -> dict:
    """A last mutation.json as the full run of 13:27 wrote it, with `results` in it."""
    run = {"load_average_at_end": [3.0, 3.5, 4.1], "children": 2, "total": {}}
    return {
        "benchmark": "mutation",
        "quick": False,
        "machine": {"cpu": "the full run's"},
        "date": "2026-12-15 13:27:19 UTC",
        "elapsed_s": 3902.1,
        "results": {**run, **results},
    }


def _use_report(tmp_path, monkeypatch, last: dict, accepted: dict | None = None) -> None:
    """The harness reads `last` as its last report and `accepted` (by name, no rules)
    from `tmp_path` instead of benchmarks/."""
    import json

    (tmp_path / "mutation.json").write_text(json.dumps(last))
    if accepted is not None:
        (tmp_path / "accepted.json").write_text(json.dumps(accepted))
        (tmp_path / "rules.json").write_text("[]")
    monkeypatch.setattr(mutation, "RESULTS", tmp_path)
    monkeypatch.setattr(mutation, "ACCEPTED", tmp_path / "accepted.json")
    monkeypatch.setattr(mutation, "RULES", tmp_path / "rules.json")


def test_reclassify_judges_the_last_survivors_again_and_runs_nothing(tmp_path, monkeypatch):
    """--reclassify: the last report's verdicts and its runs' record stay; its survivors
    are judged again with the current accepted list and text-only rule."""
    import json

    module = "cobra_drake/x.py"
    last = _last_report(
        {
            "tests": [],
            "modules": {module: {"mutants": 4, "killed": 2, "survived": 2}},
            "survivors": [
                {"module": module, "name": "a", "diff": "-    a = 1\n+    a = 2", "accepted": None},
                {
                    "module": module,
                    "name": "b",
                    "diff": '-    raise E("not in it")\n+    raise E("XXnot in itXX")',
                    "accepted": None,
                },
            ],
            "rerun": {"mutants": ["a"]},
        }
    )
    _use_report(tmp_path, monkeypatch, last, {"a": "an unread value"})
    monkeypatch.setattr(mutation, "mutate_code", lambda *a, **k: pytest.fail("ran mutmut"))
    monkeypatch.setattr(mutation, "mutate_constants", lambda *a, **k: pytest.fail("ran"))
    assert mutation.main(["--reclassify"]) == 0
    report = json.loads((tmp_path / "mutation.json").read_text())
    total = report["results"]["total"]
    assert total["survived_code_not_accepted"] == 0 and total["survived_text_only"] == 1
    assert total["accepted_equivalent"] == 1 and total["kill_rate_code"] == 1.0
    assert report["date"] == last["date"] and report["elapsed_s"] == 3902.1
    assert report["results"]["rerun"] == {"mutants": ["a"]} and report["results"]["reclassified"]


def test_merging_mutants_without_tests_replaces_their_no_tests_and_keeps_the_rest(
    tmp_path, monkeypatch
):
    """--merge-no-tests: the named mutants, which the last report had without tests, are
    counted under their new verdicts (a survivor listed, judged); every other count and
    the runs' record stay; what it cannot have counted as without tests is refused."""
    import json

    module = "cobra_drake/x.py"
    last = _last_report(
        {
            "tests": ["tests/a.py"],
            "modules": {module: {"mutants": 6, "killed": 2, "survived": 1, "no tests": 3}},
            "survivors": [
                {"module": module, "name": "m.x_f__mutmut_1", "diff": "-a = 1\n+a = 2"},
            ],
        }
    )
    rows = [
        {"module": module, "name": "m.x_g__mutmut_1", "status": "killed"},
        {"module": module, "name": "m.x_g__mutmut_2", "status": "survived"},
        {"module": module, "name": "m.x_h__mutmut_1", "status": "no tests"},  # not matched
    ]
    _use_report(tmp_path, monkeypatch, last, {"m.x_g__mutmut_2": "unread"})
    ran = []
    monkeypatch.setattr(mutation, "mutate_code", lambda children, names: ran.append(names))
    monkeypatch.setattr(mutation, "code_results", lambda: rows)
    monkeypatch.setattr(mutation, "mutant_diff", lambda name: "-b = 1\n+b = 2")
    monkeypatch.setattr(mutation, "mutate_constants", lambda *a, **k: pytest.fail("ran"))
    assert mutation.main(["--merge-no-tests", "m.x_g__*"]) == 0
    assert ran == [["m.x_g__*"]]
    report = json.loads((tmp_path / "mutation.json").read_text())
    counts = report["results"]["modules"][module]
    assert counts["no tests"] == 1 and counts["killed"] == 3 and counts["survived"] == 2
    assert counts["mutants"] == 6 and counts["accepted_equivalent"] == 1
    assert [x["name"] for x in report["results"]["survivors"]] == [
        "m.x_f__mutmut_1",
        "m.x_g__mutmut_2",
    ]
    assert report["results"]["total"]["survived_code_not_accepted"] == 1
    assert report["date"] == last["date"] and report["results"]["tests"] == ["tests/a.py"]
    merged = report["results"]["merged"]
    assert merged[0]["verdicts"] == {"killed": 1, "survived": 1}
    assert merged[0]["names"] == ["m.x_g__mutmut_1", "m.x_g__mutmut_2"]
    # the same mutants again, a survivor, or more than the module's "no tests": refused
    with pytest.raises(SystemExit, match="m.x_g__mutmut_1"):
        mutation.main(["--merge-no-tests", "m.x_g__*", "--code-report-only"])
    assert ran == [["m.x_g__*"]]  # --code-report-only: not run
    results = {**last["results"], "modules": {module: {"mutants": 6, "no tests": 1}}}
    with pytest.raises(ValueError, match="m.x_f__mutmut_1"):
        mutation.merged_no_tests(results, [{**rows[0], "name": "m.x_f__mutmut_1"}])
    with pytest.raises(ValueError, match="mutmut_2"):
        mutation.merged_no_tests(results, rows)
    with pytest.raises(ValueError, match="not run"):
        mutation.merged_no_tests(results, [{**rows[0], "status": "not checked"}])


def test_rerun_open_runs_only_the_open_survivors_keeps_the_other_verdicts_and_runs_once(
    tmp_path, monkeypatch
):
    """--rerun-open: mutmut runs the last report's open survivor alone; a mutant whose
    test files changed (mutmut reset it to "not checked") keeps the last run's kill; a
    second rerun in a row is refused (out/mutants no longer holds what it merged)."""
    import json

    module = "cobra_drake/x.py"
    f, k, h = "m.x_f__mutmut_1", "m.x_k__mutmut_1", "m.x_h__mutmut_1"
    last = _last_report(
        {
            "tests": [],
            "modules": {module: {"mutants": 3, "killed": 1, "survived": 1, "no tests": 1}},
            "survivors": [{"module": module, "name": f, "diff": "-a = 1\n+a = 2"}],
        }
    )
    _use_report(tmp_path, monkeypatch, last)
    before = [(f, "survived"), (k, "killed"), (h, "no tests")]
    after = [(f, "killed"), (k, "not checked"), (h, "no tests")]
    calls = []

    def code_results():
        rows = before if not calls else after
        return [{"module": module, "name": n, "status": s} for n, s in rows]

    monkeypatch.setattr(mutation, "code_results", code_results)
    monkeypatch.setattr(mutation, "mutate_code", lambda children, names=None: calls.append(names))
    monkeypatch.setattr(mutation, "mutate_constants", lambda *a, **k: pytest.fail("ran"))
    monkeypatch.setattr(mutation, "kept_from_last_report", lambda **k: [])
    assert mutation.main(["--rerun-open"]) == 0
    assert calls == [[f]]
    report = json.loads((tmp_path / "mutation.json").read_text())["results"]
    assert report["total"]["killed"] == 2 and report["total"]["survived"] == 0
    assert report["rerun"]["mutants"] == [f] and report["rerun"]["newly_covered"] == []
    with pytest.raises(SystemExit, match="a rerun already"):
        mutation.main(["--rerun-open"])


def test_merging_the_open_survivors_counts_their_new_verdicts_and_keeps_the_rest(
    tmp_path, monkeypatch
):
    """--merge-open, after a rerun (where --rerun-open refuses): mutmut runs the open
    survivors alone, by name; a killed one leaves the survivors and its module's
    "survived" count, one still surviving stays, the accepted and the text-only
    survivors are not run, every other count and the runs' record stay."""
    import json

    module = "cobra_drake/x.py"
    a, b, c, t = "m.x_f__mutmut_1", "m.x_f__mutmut_2", "m.x_g__mutmut_1", "m.x_g__mutmut_2"
    last = _last_report(
        {
            "tests": ["tests/a.py"],
            "modules": {module: {"mutants": 7, "killed": 2, "survived": 4, "no tests": 1}},
            "survivors": [
                {"module": module, "name": a, "diff": "-    s *= 0.5\n+    s = 0.5"},
                {"module": module, "name": b, "diff": "-    s *= 0.5\n+    s *= 1.5"},
                {"module": module, "name": c, "diff": "-    k = 0\n+    k = 1"},
                {"module": module, "name": t, "diff": '-    e = "x"\n+    e = "XXxXX"'},
            ],
            "rerun": {"mutants": [a, b]},
        }
    )
    _use_report(tmp_path, monkeypatch, last, {c: "an unread default"})
    rows = [
        {"module": module, "name": a, "status": "killed"},
        {"module": module, "name": b, "status": "survived"},
        {"module": module, "name": c, "status": "not checked"},
        {"module": module, "name": t, "status": "not checked"},
    ]
    ran = []
    monkeypatch.setattr(mutation, "mutate_code", lambda children, names: ran.append(names))
    monkeypatch.setattr(mutation, "code_results", lambda: rows)
    monkeypatch.setattr(mutation, "mutant_diff", lambda name: "-    s *= 0.5\n+    s *= 1.5")
    monkeypatch.setattr(mutation, "mutate_constants", lambda *a, **k: pytest.fail("ran"))
    assert mutation.main(["--merge-open"]) == 0
    assert ran == [[a, b]]
    report = json.loads((tmp_path / "mutation.json").read_text())
    counts = report["results"]["modules"][module]
    assert counts == {
        "mutants": 7,
        "killed": 3,
        "survived": 3,
        "no tests": 1,
        "accepted_equivalent": 1,
        "kill_rate": round((6 - 2) / 6, 4),
    }
    assert sorted(x["name"] for x in report["results"]["survivors"]) == [b, c, t]
    total = report["results"]["total"]
    assert total["survived_code_not_accepted"] == 1 and total["survived_text_only"] == 1
    assert report["date"] == last["date"] and report["results"]["rerun"] == last["results"]["rerun"]
    merged = report["results"]["merged"][0]
    assert merged["open_survivors"] and merged["verdicts"] == {"killed": 1, "survived": 1}
    # a reopened name the report did not list as surviving is refused
    with pytest.raises(ValueError, match="did not survive"):
        mutation.merged_no_tests(
            last["results"],
            [{**rows[0], "name": "m.x_h__mutmut_1"}],
            frozenset({"m.x_h__mutmut_1"}),
        )
