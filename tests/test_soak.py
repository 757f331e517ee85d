"""A short soak (the CI version of ``bow-cloth bench soak``): the person shuttles back and forth, every node in
its own process; resident memory of every process stays flat after warm-up and the latency does not grow."""
import domain_coordinator
import pytest
import yaml

from bow_cloth_bringup.bench.graph import soak_figures
from bow_cloth_bringup.cotransport import RunConfig, run
from bow_cloth_bringup.metrics import trace_from_recording
from bow_sim_bridge.person import load_path, shuttle_path

pytestmark = pytest.mark.slow


def test_shuttle_path_goes_back_and_forth():
    data = shuttle_path(25.0)
    assert [s["phase"] for s in data["segments"][:4]] == ["back up", "pause", "forward", "pause"]
    assert data["segments"][-1]["until"] >= 25.0


def test_short_soak_memory_and_latency_stay_flat(tmp_path, monkeypatch):
    path = tmp_path / "shuttle.yaml"
    path.write_text(yaml.safe_dump(shuttle_path(30.0), sort_keys=False))
    assert load_path(str(path)).duration >= 30.0
    with domain_coordinator.domain_id() as domain:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
        s = run(RunConfig(path=str(path), out=str(tmp_path / "soak"), processes=True, quiet=True, keyframes=(),
                          record_images=False, perception="ground_truth", start_delay=2.0, memory_period=1.0))
    assert s["completed"], s["reason"]
    trace, _, _ = trace_from_recording(tmp_path / "soak" / "recording.mcap")
    fig = soak_figures(s, trace.arrays()["desired"])
    growth = {k: v for k, v in fig.items() if k.endswith("growth_pct")}
    assert {"memory_fake_bow_growth_pct", "memory_wholebody_qp_growth_pct", "memory_task_controller_growth_pct",
            "memory_this_process_growth_pct"} <= set(growth)
    assert all(v < 10.0 for v in growth.values()), growth
    assert fig["latency_last_fifth_median_s"] <= fig["latency_first_fifth_median_s"] + 0.02, fig
