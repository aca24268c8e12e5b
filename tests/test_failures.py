"""Why agents fail: each agent's episode ends by reason and its failures by the command at their end, counted
by hand on a few lines, and in Table III."""

from __future__ import annotations

from test_table3 import line

from gazeattn.reports.failures import end_counts, failure_markdown
from gazeattn.reports.table3 import write_table


def _lines() -> list[dict]:
    ends = [("raw", 1, True, "goal", "none"), ("raw", 1, False, "route_deviation", "left"),
            ("raw", 2, False, "collision", "left"), ("raw", 2, False, "timeout", "follow"),
            ("dual", 1, True, "goal", "none"), ("dual", 2, False, "blocked", None)]  # None: a drive before end_command
    out = []
    for agent, seed, success, end, command in ends:
        r = line(agent, seed, "one_turn", "training", success, 100.0 if success else 40.0, 50.0)
        r["end"] = end
        if command is not None:
            r["end_command"] = command
        out.append(r)
    return out


def test_ends_and_failed_commands_pooled_over_seeds():
    counts = end_counts(_lines())
    assert counts["raw"]["end"] == {"goal": 1, "route_deviation": 1, "collision": 1, "timeout": 1}
    assert counts["raw"]["command"] == {"left": 2, "follow": 1}  # the success is not a failure at "none"
    assert counts["dual"]["command"] == {"unknown": 1}


def test_the_tables_list_every_agent_in_order_with_its_counts():
    text = failure_markdown(_lines(), ["raw", "dual", "hard"])
    assert "| Agent | episodes | goal | collision | route_deviation | blocked | timeout |" in text  # ENDS' order
    assert "| raw | 4 | 1 | 1 | 1 | 0 | 1 |" in text and "| dual | 2 | 1 | 0 | 0 | 1 | 0 |" in text
    assert "| hard | 0 | 0 | 0 | 0 | 0 | 0 |" in text  # an agent without episodes: zeros, not a missing row
    assert "| Agent | failed | follow | left | unknown |" in text  # only the commands some failure ended at
    assert "| raw | 3 | 1 | 2 | 0 |" in text and "| dual | 1 | 0 | 0 | 1 |" in text


def test_table3_ends_with_why_the_agents_failed(tmp_path):
    text = write_table(_lines(), tmp_path / "table3.md")
    assert text.index("Episode ends") > text.index("P(improvement)")
    assert "| raw | 3 | 1 | 2 | 0 |" in text and (tmp_path / "table3.md").read_text() == text
