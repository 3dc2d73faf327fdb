"""bench/catalogue.py: the row of one CLI run and the docs section it rewrites (no timings
asserted).  The rows are checked against the run's own ``--json`` and the scene's declaration."""

import json
import os
import subprocess

import pytest
import yaml
from script_module import load_script

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def cat():
    return load_script("bench/catalogue.py")


def test_the_catalogue_is_every_scene_file(cat):
    files = cat.scene_files()
    for d in cat.SCENE_DIRS:
        on_disk = {f for f in os.listdir(os.path.join(ROOT, d)) if f.endswith(".yaml")}
        assert {os.path.basename(f) for f in files if os.path.dirname(f) == d} == on_disk


def test_a_row_is_the_declared_integrator_through_the_cli(cat, tmp_path):
    short = tmp_path / "short.yaml"
    short.write_text(
        yaml.safe_dump(
            {
                "name": "short",
                "integrator": {"name": "radau", "rtol": 1e-4},
                "schedule": {"hold_s": 0.02, "motions_deg": [[6, 6]]},
            }
        )
    )
    row = cat.run_scene(str(short), 600)
    assert (row["integrator"], row["jacobian"], row["rtol"]) == ("radau", "analytic", 1e-4)
    assert row["outcome"] == "ok" and row["exit"] == 0 and row["steps"] > 0
    assert 0 < row["cpu_s"] and 0 < row["integration_s"] < row["process_s"]
    assert row["sim_time_s"] == pytest.approx(0.02)
    ref = json.loads(
        subprocess.run(
            cat.command() + ["simulate", str(short), "--json"],
            capture_output=True,
            text=True,
            timeout=600,
            env=dict(os.environ, PYTHONPATH=ROOT),
        ).stdout
    )
    assert (row["steps"], row["nlu"]) == (ref["steps"], ref["nlu"])  # deterministic run
    # a hard scene that leaves validity (test_hard_cases: contact lost, "dn"): the row names
    # the diagnosis and still has the integrator and counters of the run up to the stop
    r2 = cat.run_scene("config/scenes/hard/contact_opens.yaml", 600)
    assert r2["scene"] == "hard/contact_opens" and r2["exit"] == 1
    assert r2["outcome"].startswith("dn at t = ") and r2["integrator"] == "radau"
    assert r2["jacobian"] == "analytic" and r2["steps"] > 0


def test_the_docs_section_is_replaced_and_the_rest_kept(cat, tmp_path):
    md = tmp_path / "accuracy.md"
    md.write_text(f"# head\n\n{cat.BEGIN}\nold table\n{cat.END}\n\n<!-- other:begin -->x\n")
    rows = [
        dict.fromkeys(cat.COLUMNS)
        | dict(
            scene="a",
            integrator="radau",
            jacobian="analytic",
            rtol=1e-6,
            process_s=1.5,
            outcome="ok",
        ),
        dict.fromkeys(cat.COLUMNS)
        | dict(scene="b", integrator="rk4", step_s=1e-5, process_s=cat.TARGET_S + 1, outcome="ok"),
    ]
    cat.write_md(str(md), cat.section(rows, []))
    text = md.read_text()
    assert text.startswith("# head\n") and text.endswith("<!-- other:begin -->x\n")
    assert "old table" not in text and text.count(cat.BEGIN) == 1
    assert "| a | radau | analytic | rtol 1e-06 |" in text
    assert "(> target)" in text and "Beyond the target in wall time: b;" in text
    assert "one run of single cold processes" in text.lower() and "load average" in text
