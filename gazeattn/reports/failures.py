"""Why the agents fail in the closed loop: per agent, how its episodes ended (the goal, or the reason it stopped:
a collision, a route deviation, blocked, the time-out, a cut at max_steps) and, of the failed episodes, the
high-level command being followed when each ended (`end_command` of `gazeattn drive`'s lines), pooled over the
agent's seeds. The offline side of the same question is Table II's per-command errors."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence

from gazeattn.synthetic.infractions import ENDS
from gazeattn.vocab import COMMANDS

__all__ = ["FAILURE_NOTE", "end_counts", "failure_markdown"]

FAILURE_NOTE = (
    "How the episodes ended, pooled over each agent's seeds: reached the goal, or the reason it stopped; then, of "
    "the failed episodes, the command being followed at the end (where on the route the agent failed; "
    "`end_command` in episodes.jsonl, not recorded by drives before it existed: unknown). Compare with Table II's "
    "per-command errors."
)
MAX_STEPS = "max_steps"  # a smoke run's cut (`gazeattn drive --max_steps`), not an end of the suite
UNKNOWN = "unknown"


def end_counts(lines: Sequence[Mapping]) -> dict[str, dict[str, Counter]]:
    """Per agent: {"end": episodes per end reason, "command": failed episodes per command at their end}."""
    out: dict[str, dict[str, Counter]] = {}
    for r in lines:
        counts = out.setdefault(str(r["agent"]), {"end": Counter(), "command": Counter()})
        counts["end"][str(r.get("end") or ("goal" if r["success"] else UNKNOWN))] += 1
        if not r["success"]:
            counts["command"][str(r.get("end_command") or UNKNOWN)] += 1
    return out


def failure_markdown(lines: Sequence[Mapping], agents: Sequence[str]) -> str:
    """The two Markdown tables (ends by reason; failures by command), one row per agent in `agents`' order."""
    counts = end_counts(lines)
    seen = {e for c in counts.values() for e in c["end"]}
    ends = [e for e in (*ENDS, MAX_STEPS) if e in seen] + sorted(seen - {*ENDS, MAX_STEPS})
    failed_commands = {c for v in counts.values() for c in v["command"]}
    commands = [c for c in (*COMMANDS, UNKNOWN) if c in failed_commands]
    head = ["Agent", "episodes", *ends]
    out = ["Episode ends", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for agent in agents:
        c = counts.get(agent, {"end": Counter()})["end"]
        out.append("| " + " | ".join([agent, str(sum(c.values())), *(str(c[e]) for e in ends)]) + " |")
    head = ["Agent", "failed", *commands]
    out += ["", "Failed episodes by the command at their end", "", "| " + " | ".join(head) + " |",
            "|" + "---|" * len(head)]
    for agent in agents:
        c = counts.get(agent, {"command": Counter()})["command"]
        out.append("| " + " | ".join([agent, str(sum(c.values())), *(str(c[k]) for k in commands)]) + " |")
    return "\n".join(out) + "\n"
