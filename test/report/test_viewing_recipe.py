"""The RViz recipes (report and README) never run robot_state_publisher next to a flat /tf."""
from __future__ import annotations

import re
from pathlib import Path

from constrained_mocap_ros.report.html import write_report


def _blocks_with_robot_state_publisher(text: str, pattern: str) -> list[str]:
    return [b for b in re.findall(pattern, text, flags=re.S) if 'robot_state_publisher robot_state_publisher' in b]


def test_the_report_recipe_runs_robot_state_publisher_only_with_tf_mode_root(tmp_path: Path):
    text = write_report(tmp_path, [], wall_s=0.0).read_text(encoding='utf-8')
    blocks = _blocks_with_robot_state_publisher(text, r'<pre>(.*?)</pre>')
    assert blocks and all('--set tf_mode=root' in b for b in blocks), blocks


def test_the_readme_recipe_runs_robot_state_publisher_only_with_tf_mode_root(repo_root: Path):
    text = (repo_root / 'README.md').read_text(encoding='utf-8')
    blocks = _blocks_with_robot_state_publisher(text, r'```bash\n(.*?)```')
    assert blocks and all('--set tf_mode=root' in b for b in blocks), blocks
