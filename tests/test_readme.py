"""The README holds exactly two set-up commands, and CI runs the second one."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_two_commands_and_ci_runs_the_test_command():
    blocks = re.findall(r"```sh\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    assert len(blocks) == 2, "README must hold exactly two set-up commands"
    main_job, tests = (b.strip() for b in blocks)
    for command in (main_job, tests):
        assert "\n" not in command
        assert "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in command and "AMENT_PREFIX_PATH=" in command
    assert "bow-cloth run" in main_job and "pytest" in tests
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line and not line.startswith("#")]
    assert tests in ci
