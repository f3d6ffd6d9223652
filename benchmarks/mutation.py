"""Mutation testing of the physics core (`make mutate`): do the fast physics tests notice
when the physics is changed?

Two kinds of mutants:

* code: mutmut 3 (configured in pyproject.toml, [tool.mutmut]) mutates the functions of
  the physics-core modules and runs the tests that cover each one;
* constants: mutmut does not mutate module-level code, so this script changes each
  number of cobra_drake/constants.py in turn (floats x1.1, integers +1, booleans
  negated), regenerates the SDF from it as `make model` would, and runs the same tests
  without the one that compares the checked-in SDF with the generator (that test would
  kill every mutant without saying whether the physics is checked).

Writes benchmarks/results/mutation.json: per module the mutants, killed, survived, timed
out and not covered, the kill rate, and every survivor with its diff, marked accepted
(with the reason, from benchmarks/mutation_accepted.json) or not.

    python benchmarks/mutation.py [--children N] [--skip-code] [--skip-constants]
                                  [--constants NAME ...] [--rerun-open] [--reclassify]
                                  [--merge-no-tests GLOB ...] [--merge-open]

`--rerun-open` reruns with mutmut only the code mutants the last report left open
(survived, not text-only, not accepted by the current lists) against the current tests,
and rewrites the report: those mutants get their new verdicts, every other mutant keeps
the last run's (mutmut itself resets the verdicts of every function whose test files
changed; that is sound only when tests were added, not weakened, since the last run),
the constants keep their report; mutants that had no tests and that a changed test now
covers are run too. The report's `rerun` says which numbers are whose. After a rerun,
out/mutants no longer holds the verdicts it merged: the next rerun needs `make mutate`.
`--reclassify` judges the last report's survivors again with the current accepted
lists and text-only rule, without running anything (dated in `reclassified`).
`--merge-no-tests GLOB ...` runs mutmut on the code mutants whose names match (say the
functions a moved test now covers) and merges their verdicts into the last report in
place of the "no tests" it gave them (with `--code-report-only`, the verdicts mutmut
recorded in out/mutants, without running). The report keeps counts, not each mutant's
verdict, so it refuses what it can tell was not "no tests" (a survivor, a mutant merged
before, more mutants than a module's "no tests"); the caller checks the rest (the full
run's out/mutants). Every other verdict and the runs' record stay; `merged` says when
and what. `--merge-open` does the same for the code mutants the last report left open
(survived, not text-only, not accepted): their new verdicts in place of "survived", the
ones killed leave the survivors. It needs no out/mutants of the last run (a fresh clone's
will do), so it works where `--rerun-open` refuses (after a rerun or a merge).
"""

from __future__ import annotations

import argparse
import ast
import fnmatch
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
RESULTS = HERE / "results"
ACCEPTED = HERE / "mutation_accepted.json"  # one mutant by name: its reason
RULES = HERE / "mutation_equivalent_rules.json"  # a kind of mutant in named functions
SDF_TEST = "tests/test_model.py::test_checked_in_sdf_is_the_generators_default_output"
COPIED = ("cobra_drake", "tests", "scenarios", "models", "notebooks", "benchmarks")


def mutmut_config() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["mutmut"]


def test_files() -> list[str]:
    """The fast physics tests both kinds of mutants run against."""
    return list(mutmut_config()["pytest_add_cli_args_test_selection"])


# ------------------------------------------------------------------ constants


def constant_mutants(source: str) -> list[dict]:
    """Every numeric literal of a module-level assignment: name, position, old and new
    text. Floats x1.1, integers +1, booleans negated."""
    mutants = []
    for node in ast.parse(source).body:
        if not isinstance(node, ast.Assign | ast.AnnAssign) or node.value is None:
            continue
        targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        name = ",".join(t.id for t in targets if isinstance(t, ast.Name))
        literals = [
            n
            for n in ast.walk(node.value)
            if isinstance(n, ast.Constant) and isinstance(n.value, int | float)
        ]
        for k, lit in enumerate(sorted(literals, key=lambda n: n.col_offset)):
            value = lit.value
            if isinstance(value, bool):
                new = str(not value)
            elif isinstance(value, int):
                new = str(value + 1)
            else:
                new = repr(value * 1.1)
            mutants.append(
                {
                    "name": f"{name}[{k}]" if len(literals) > 1 else name,
                    "line": lit.lineno,
                    "col": lit.col_offset,
                    "end_col": lit.end_col_offset,
                    "old": ast.get_source_segment(source, lit),
                    "new": new,
                }
            )
    return mutants


def apply_mutant(source: str, mutant: dict) -> str:
    lines = source.splitlines(keepends=True)
    i = mutant["line"] - 1
    line = lines[i]
    assert line[mutant["col"] : mutant["end_col"]] == mutant["old"], mutant
    lines[i] = line[: mutant["col"]] + mutant["new"] + line[mutant["end_col"] :]
    return "".join(lines)


def copy_repo(dest: Path) -> None:
    """What the tests need of the repository, copied to `dest`."""
    for name in COPIED:
        shutil.copytree(
            REPO / name, dest / name, ignore=shutil.ignore_patterns("__pycache__", "results")
        )
    shutil.copy(REPO / "pyproject.toml", dest / "pyproject.toml")


def _run(cmd: list[str], cwd: Path, timeout: float) -> int:
    # cwd first on sys.path (python -m), so the copy is imported, not the editable install
    env = {**os.environ, "PYTHONPATH": str(cwd), "PYTHONDONTWRITEBYTECODE": "1"}
    try:
        done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return -1
    return done.returncode


def run_constant_mutant(
    workdir: Path, original: str, mutant: dict, timeout: float, tests: list[str] | None = None
) -> dict:
    """Applies one constant mutant in `workdir` (a copy of the repository), regenerates
    both SDF copies, runs `tests` (default: the physics tests); restores the original."""
    constants = workdir / "cobra_drake" / "constants.py"
    constants.write_text(apply_mutant(original, mutant))
    start = time.perf_counter()
    py = sys.executable
    status = "killed"
    for sdf in ("cobra_drake/models/sdf/cobra.sdf", "models/sdf/cobra.sdf"):
        if _run([py, "-m", "cobra_drake.cli.main", "model", "--out", sdf], workdir, 120) != 0:
            status = "killed"  # the generator refuses the model
    if status == "killed":
        code = _run(
            [py, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--deselect", SDF_TEST]
            + (tests or test_files()),
            workdir,
            timeout,
        )
        status = {0: "survived", 1: "killed", -1: "timeout"}.get(code, f"error (exit {code})")
    constants.write_text(original)
    for sdf in ("cobra_drake/models/sdf/cobra.sdf", "models/sdf/cobra.sdf"):
        shutil.copy(REPO / sdf, workdir / sdf)
    return {**mutant, "status": status, "seconds": round(time.perf_counter() - start, 1)}


def mutate_constants(children: int, only: list[str] | None = None, timeout=1800.0) -> list:
    original = (REPO / "cobra_drake" / "constants.py").read_text()
    mutants = constant_mutants(original)
    if only:
        mutants = [m for m in mutants if m["name"].split("[")[0] in only]
    with tempfile.TemporaryDirectory(prefix="cobra-mutate-") as tmp:
        workdirs = []
        for k in range(max(1, min(children, len(mutants)))):
            workdirs.append(Path(tmp) / f"w{k}")
            copy_repo(workdirs[-1])
        free = list(workdirs)

        def one(mutant):
            workdir = free.pop()
            try:
                result = run_constant_mutant(workdir, original, mutant, timeout)
            finally:
                free.append(workdir)
            print(f"[mutate] constants {result['name']}: {result['status']}", flush=True)
            return result

        with ThreadPoolExecutor(len(workdirs)) as pool:
            return list(pool.map(one, mutants))


# ------------------------------------------------------------------ code (mutmut)


def mutate_code(children: int, names: list[str] | None = None) -> int:
    """Runs mutmut on every mutant, or on the named ones only."""
    cmd = [str(Path(sys.executable).with_name("mutmut")), "run", "--max-children", str(children)]
    cmd += names or []
    (REPO / "out").mkdir(exist_ok=True)
    with open(REPO / "out" / "mutmut.log", "w") as log:
        return subprocess.run(cmd, cwd=REPO, stdout=log, stderr=subprocess.STDOUT).returncode


def code_results() -> list[dict]:
    """Every code mutant's status from mutmut's own records (out/mutants/**/*.meta)."""
    from mutmut.stats import status_by_exit_code

    mutants_dir = REPO / mutmut_config()["mutants_dir"]
    rows = []
    for meta in sorted(mutants_dir.glob("cobra_drake/**/*.py.meta")):
        module = str(meta.relative_to(mutants_dir)).removesuffix(".meta")
        for key, code in json.loads(meta.read_text())["exit_code_by_key"].items():
            rows.append({"module": module, "name": key, "status": status_by_exit_code[code]})
    return rows


def open_survivors(results: dict, accepted: dict, rules: list) -> list[str]:
    """Names of the code mutants a report's `results` left open: survived, and neither
    text-only nor accepted by the current lists."""
    return [
        x["name"]
        for x in results.get("survivors", [])
        if x["module"] != "cobra_drake/constants.py"
        and not text_only(x["diff"])
        and not accepted_reason(x["name"], x["diff"], accepted, rules)
    ]


def merged_rows(before: list[dict], after: list[dict], rerun: set[str]) -> list[dict]:
    """The code rows after rerunning the mutants `rerun`: theirs (and those of mutants that
    did not exist before) from `after`, every other one's from `before`."""
    old = {(r["module"], r["name"]): r for r in before}
    return [
        r
        if r["name"] in rerun or (r["module"], r["name"]) not in old
        else old[r["module"], r["name"]]
        for r in after
    ]


def newly_covered(before: list[dict], after: list[dict]) -> list[str]:
    """Mutants that had no tests before and that mutmut reset (to "not checked") because
    a changed test now covers their function: they must be run, not given the old
    verdict."""
    old = {(r["module"], r["name"]): r["status"] for r in before}
    return [
        r["name"]
        for r in after
        if r["status"] == "not checked" and old.get((r["module"], r["name"])) == "no tests"
    ]


def merged_no_tests(results: dict, rows: list[dict], reopened: frozenset = frozenset()) -> dict:
    """The per-module counts of a report's `results` with the code mutants `rows`, which
    it counted as having no tests (or, those named in `reopened`, as surviving), under
    their new verdicts (rows still without tests stay so). Raises ValueError for a row
    not run, or one the report cannot have counted so: a survivor not reopened, merged
    before, beyond its module's count."""
    survivors = {x["name"] for x in results.get("survivors", [])}
    known = survivors | {n for m in results.get("merged", []) for n in m["names"]}
    modules = {module: dict(counts) for module, counts in results["modules"].items()}
    for r in rows:
        was = "survived" if r["name"] in reopened else "no tests"
        if r["status"] == was:
            continue
        counts = modules.get(r["module"], {})
        if r["status"] == "not checked":
            raise ValueError(f"{r['name']} was not run")
        if was == "survived" and r["name"] not in survivors:
            raise ValueError(f"{r['name']} did not survive in the last report")
        if (was == "no tests" and r["name"] in known) or counts.get(was, 0) < 1:
            raise ValueError(f"{r['name']} did not have '{was}' in the last report")
        counts[was] -= 1
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return modules


def mutant_diff(name: str) -> str:
    mutmut = str(Path(sys.executable).with_name("mutmut"))
    done = subprocess.run([mutmut, "show", name], cwd=REPO, capture_output=True, text=True)
    lines = [
        ln for ln in done.stdout.splitlines() if ln.startswith(("-", "+")) and ln[1:2] != ln[0]
    ]
    return "\n".join(lines[:6])


# ------------------------------------------------------------------ report

STRING = re.compile(r"""("[^"]*"|'[^']*')""")
# a loop's or comprehension's `for x in y`, y without string literals: iteration, not a test
LOOP_IN = re.compile(r"""\bfor\s+[\w\s,()]+?\s+in\s+(?![^"]*"")""")


def accepted_reason(name: str, diff: str, accepted: dict, rules: list) -> str | None:
    """Why a surviving mutant is accepted as equivalent, or None. By name first; then the
    first rule whose `mutants` glob matches the name and whose `change` regex matches
    every added line of the diff (rules outlive mutmut's renumbering of a function's
    mutants; each names its functions and the exact kind of change)."""
    if name in accepted:
        return accepted[name]
    added = [ln[1:] for ln in diff.splitlines() if ln.startswith("+")]
    for rule in rules:
        if (
            added
            and fnmatch.fnmatchcase(name, rule["mutants"])
            and all(re.search(rule["change"], ln) for ln in added)
        ):
            return rule["reason"]
    return None


def text_only(diff: str) -> bool:
    """True when a mutant changes nothing but the text of string literals outside any
    comparison: an error message, a label, a summary's key or description (no physical
    result can change; a test may still want the text). The comparisons are looked for
    in the code around the strings (an " in " inside a message is text), and a `for x in
    y` over no string literal is iteration, not membership."""
    minus = [ln[1:] for ln in diff.splitlines() if ln.startswith("-")]
    plus = [ln[1:] for ln in diff.splitlines() if ln.startswith("+")]
    if not minus or len(minus) != len(plus):
        return False
    for a, b in zip(minus, plus):
        code = STRING.sub('""', a)
        if a == b or code != STRING.sub('""', b):
            return False
        code = LOOP_IN.sub("for ", code)
        if any(op in code for op in ("==", "!=", " in ", ".startswith(", ".endswith(")):
            return False
    return True


def summarize(rows: list[dict], accepted: set | dict) -> dict:
    modules = {}
    for row in rows:
        m = modules.setdefault(row["module"], {"mutants": 0})
        m["mutants"] += 1
        m[row["status"]] = m.get(row["status"], 0) + 1
        if row["status"] == "survived" and row["name"] in accepted:
            m["accepted_equivalent"] = m.get("accepted_equivalent", 0) + 1
    for m in modules.values():
        checked = m["mutants"] - m.get("no tests", 0) - m.get("not checked", 0)
        real = m.get("survived", 0) - m.get("accepted_equivalent", 0)
        m["kill_rate"] = round((checked - real) / checked, 4) if checked else None
    return modules


def kept_from_last_report(skip_code: bool, skip_constants: bool) -> list:
    """(module, counts, survivors) of the part not rerun, from the last mutation.json:
    code and constants can be run separately and still give one report."""
    path = RESULTS / "mutation.json"
    if not (skip_code or skip_constants) or not path.exists():
        return []
    last = json.loads(path.read_text()).get("results", {})
    constants = "cobra_drake/constants.py"
    keep = (lambda m: m == constants) if skip_constants else (lambda m: m != constants)
    return [
        (module, counts, [s for s in last.get("survivors", []) if s["module"] == module])
        for module, counts in last.get("modules", {}).items()
        if keep(module)
    ]


def rerun_open(children: int, accepted: dict, rules: list) -> tuple[list[dict], dict]:
    """--rerun-open: mutmut on the code mutants the last report left open (and on those
    without tests that a changed test now covers); (every code row, the `rerun` record)."""
    last = json.loads((RESULTS / "mutation.json").read_text())
    if "rerun" in last["results"]:
        # mutmut reset the verdicts the last rerun merged: out/mutants no longer has them
        raise SystemExit("--rerun-open: the last report is a rerun already; run make mutate")
    names = open_survivors(last["results"], accepted, rules)
    before = code_results()
    if names:
        mutate_code(children, names)
    covered = newly_covered(before, code_results())
    if covered:
        mutate_code(children, covered)
    rows = merged_rows(before, code_results(), set(names) | set(covered))
    rerun = {
        "of_report": {"date": last["date"], "elapsed_s": last["elapsed_s"]},
        "mutants": names,
        "newly_covered": covered,
    }
    return rows, rerun


def merge_no_tests(
    args, start: float, reopened: frozenset = frozenset()
) -> tuple[list[dict], dict, dict]:
    """--merge-no-tests (and --merge-open, the open survivors `reopened` by name): mutmut
    on the mutants matching args.merge_no_tests (unless --code-report-only); (their rows,
    the last report's per-module counts with them merged, the `merged` record)."""
    last = json.loads((RESULTS / "mutation.json").read_text())
    if not args.code_report_only:
        mutate_code(args.children, args.merge_no_tests)
    rows = [
        r
        for r in code_results()
        if any(fnmatch.fnmatchcase(r["name"], g) for g in args.merge_no_tests)
    ]
    try:
        merged_modules = merged_no_tests(last["results"], rows, reopened)
    except ValueError as e:
        raise SystemExit(f"--merge-no-tests: {e}") from None
    verdicts = {}
    for r in rows:
        verdicts[r["status"]] = verdicts.get(r["status"], 0) + 1
    merge = {
        **({"open_survivors": True} if reopened else {}),
        "mutants": args.merge_no_tests,
        "tests": test_files(),  # the selection these verdicts were run against
        "names": [r["name"] for r in rows if r["status"] != "no tests"],
        "verdicts": verdicts,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "elapsed_s": round(time.perf_counter() - start, 1),
        "load_average_at_end": list(os.getloadavg()),
        "children": args.children,
    }
    return rows, merged_modules, merge


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--children", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--skip-code", action="store_true")
    parser.add_argument(
        "--code-report-only",
        action="store_true",
        help="report mutmut's recorded results (out/mutants) without running it",
    )
    parser.add_argument("--skip-constants", action="store_true")
    parser.add_argument("--constants", nargs="*", help="only these constants (by name)")
    parser.add_argument(
        "--reclassify",
        action="store_true",
        help="judge the last report's survivors again with the current lists, without running",
    )
    parser.add_argument(
        "--rerun-open",
        action="store_true",
        help="rerun only the code mutants the last report left open, with the current tests",
    )
    parser.add_argument(
        "--merge-no-tests",
        nargs="+",
        metavar="GLOB",
        help="run the code mutants named (globs) that the last report had without tests, "
        "and merge their verdicts into it",
    )
    parser.add_argument(
        "--merge-open",
        action="store_true",
        help="run the code mutants the last report left open and merge their verdicts into it",
    )
    args = parser.parse_args(argv)
    if args.reclassify:
        args.skip_code = args.skip_constants = True
    sys.path.insert(0, str(HERE))
    from run_all import machine

    start = time.perf_counter()
    accepted = json.loads(ACCEPTED.read_text()) if ACCEPTED.exists() else {}
    rules = json.loads(RULES.read_text()) if RULES.exists() else []
    rows = []
    rerun = merge = None
    if args.rerun_open:
        rows, rerun = rerun_open(args.children, accepted, rules)
        args.skip_code = args.skip_constants = True  # the rows are complete; constants kept
    reopened = frozenset()
    if args.merge_open:  # the open survivors by name, as globs that match only themselves
        last = json.loads((RESULTS / "mutation.json").read_text())
        reopened = frozenset(open_survivors(last["results"], accepted, rules))
        if not reopened:
            raise SystemExit("--merge-open: the last report leaves no mutant open")
        args.merge_no_tests = sorted(reopened)
    if args.merge_no_tests:
        rows, merged_modules, merge = merge_no_tests(args, start, reopened)
        args.skip_code = args.skip_constants = True
    if not args.skip_code:
        if not args.code_report_only:
            mutate_code(args.children)
        rows += code_results()
    if not args.skip_constants:
        for r in mutate_constants(args.children, args.constants):
            rows.append({"module": "cobra_drake/constants.py", **r})
    survivors = []
    for r in rows:
        if r["status"] != "survived":
            continue
        diff = mutant_diff(r["name"]) if "old" not in r else f"-{r['old']}\n+{r['new']}"
        survivors.append(
            {
                "module": r["module"],
                "name": r["name"],
                "diff": diff,
                "accepted": accepted_reason(r["name"], diff, accepted, rules),
            }
        )
    accepted_names = {x["name"] for x in survivors if x["accepted"]}
    modules = summarize(rows, accepted_names)
    if args.reclassify or merge:
        last = json.loads((RESULTS / "mutation.json").read_text())
        rerun = last["results"].get("rerun")
        survivors_of = [
            x for x in last["results"]["survivors"] if x["name"] not in reopened
        ] + survivors
        survivors = []
        kept = [
            (module, counts, [x for x in survivors_of if x["module"] == module])
            for module, counts in (merged_modules if merge else last["results"]["modules"]).items()
        ]
    else:
        kept = kept_from_last_report(
            skip_code=args.skip_code and rerun is None, skip_constants=args.skip_constants
        )
    for module, counts, module_survivors in kept:
        for survivor in module_survivors:  # the accepted list may have grown since
            survivor["accepted"] = accepted_reason(
                survivor["name"], survivor["diff"], accepted, rules
            )
        counts["accepted_equivalent"] = sum(1 for x in module_survivors if x["accepted"])
        checked = counts["mutants"] - counts.get("no tests", 0) - counts.get("not checked", 0)
        real = counts.get("survived", 0) - counts["accepted_equivalent"]
        counts["kill_rate"] = round((checked - real) / checked, 4) if checked else None
        modules[module] = counts
        survivors += module_survivors
    for survivor in survivors:
        survivor["text_only"] = text_only(survivor["diff"])
    total = {
        k: sum(m.get(k, 0) for m in modules.values())
        for k in ("mutants", "killed", "survived", "timeout", "no tests", "accepted_equivalent")
    }
    checked = total["mutants"] - total["no tests"]
    total["survived_text_only"] = sum(1 for x in survivors if x["text_only"])
    total["survived_code_not_accepted"] = sum(
        1 for x in survivors if not x["text_only"] and not x["accepted"]
    )
    total["kill_rate"] = (
        round((checked - total["survived"] + total["accepted_equivalent"]) / checked, 4)
        if checked
        else None
    )
    # what can change a physical result: the text-only mutants left out
    code = checked - total["survived_text_only"]
    total["kill_rate_code"] = (
        round((code - total["survived_code_not_accepted"]) / code, 4) if code else None
    )
    report = {  # the layout of run_all.py's results files
        "benchmark": "mutation",
        "quick": False,
        "machine": machine(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "elapsed_s": round(time.perf_counter() - start, 1),
        "results": {
            "load_average_at_end": list(os.getloadavg()),
            "children": args.children,
            "tests": test_files(),
            "total": total,
            "modules": modules,
            "survivors": survivors,
            **({"rerun": rerun} if rerun else {}),
        },
    }
    if args.reclassify or merge:  # the runs' record stays; a judgement or merge is dated apart
        report.update(date=last["date"], elapsed_s=last["elapsed_s"], machine=last["machine"])
        report["results"]["load_average_at_end"] = last["results"]["load_average_at_end"]
        report["results"]["children"] = last["results"]["children"]
        report["results"]["tests"] = last["results"]["tests"]
        for key in ("reclassified", "merged"):
            if key in last["results"]:
                report["results"][key] = last["results"][key]
    if args.reclassify:
        report["results"]["reclassified"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    if merge:
        report["results"]["merged"] = report["results"].get("merged", []) + [merge]
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "mutation.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps({"total": total}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
