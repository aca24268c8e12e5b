"""Table III: the agents driving the CoRL2017 suite in the synthetic world (`gazeattn drive`'s episodes.jsonl).

Per agent, mean ± std over its seeds (ddof 1; 0 for one seed) of each seed's success rate per task and
condition and over all episodes, mean route completion and the leaderboard's driving score (per-episode route
completion x infraction penalty, averaged: `gazeattn.driving.scores`). Km per infraction of each kind is CoRL2017's
km driven / infractions, pooled over the agent's seeds (a seed without an infraction of a kind has an infinite
figure, whose mean would say nothing); ∞ where none happened. The expert's row comes first, the image-blind
agent's last, the trained agents between them in Table II's order.

A third table gives each agent's success rate and driving score with a 95% interval (gazeattn.stats: the
t interval over seeds, the crossed components' where its seeds drove the same episodes; an agent of one seed,
as the expert and the blind agent: its episodes alone), and each trained agent against raw: the difference in points (success) and in score, its
interval, the probability of improvement over seeds and the verdict on "better than raw" (claim "above",
higher is better). Where every seed of both drove the same episodes (one drive of one suite), the interval is
the crossed design's t (gazeattn.stats.tinterval): the variance of the difference from the seeds x episodes
components (seeds, the episodes' difference between the agents, residual), each counted once, so a route hard
for both counts on both sides alike; where both agents are the same seeds as well (a seed fixes the training
order), the components are those of the per-seed differences (paired). Otherwise the t interval of the seeds'
means. Fewer than 3 seeds a side: "too few seeds" (docs/statistics.md). Not the crossed bootstrap: it counts
the residual about three times, so its intervals are wider than the design needs (they covered 99.5%, not
95%, in simulation). The expert and the image-blind agent are the bounds, not compared.

Then what a design would take (gazeattn.stats.design): for each trained agent against raw whose seeds all drove
the same episodes, the variance components of the success difference (seeds, episodes, residual), the half-width
of the interval above, the components' normal half-width at this design and the seeds per agent that would bring
it to TARGET points at this many episodes per seed and at 2x and 4x as many (seeds drawn apart; paired seeds do
at least as well where the seeds' effects agree).

Last, why they fail (gazeattn.reports.failures): each agent's episodes by how they ended, and its failed episodes
by the command being followed at the end.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from gazeattn import ownership
from gazeattn.driving.drive import EPISODES, read_episodes
from gazeattn.driving.scores import driving_score
from gazeattn.errors import DataError
from gazeattn.io import atomic_path
from gazeattn.reports.failures import FAILURE_NOTE, failure_markdown
from gazeattn.reports.table2 import AGENT_ORDER, REFERENCE
from gazeattn.stats import Comparison, Estimate, compare, group_mean_interval
from gazeattn.stats.design import crossed_difference, seeds_for
from gazeattn.stats.tinterval import crossed_mean_pivot, mean_pivot
from gazeattn.synthetic.goals import TASKS
from gazeattn.synthetic.infractions import INFRACTIONS

__all__ = ["collect", "cells_of", "summarise", "episode_items", "same_episodes", "same_seeds", "intervals",
           "comparisons", "markdown", "design_markdown", "write_table", "table3"]

ORDER = ("expert", *(a for a in AGENT_ORDER if not a.startswith("blind")))  # then others by name, then blind
CONDITION_ORDER = ("training", "new_weather", "new_town", "new_town_weather")
SEED_METRICS = ("success_rate", "route_completion", "driving_score")
BOUNDS = ("expert", "blind")  # not agents under test: never compared with raw
# the metrics with intervals: (name, label, the episode's value)
EPISODE_METRICS = (("success_rate", "success (%)", lambda r: 100.0 * float(r["success"])),
                   ("driving_score", "driving score", driving_score))
RANGES = {"success_rate": (0.0, 100.0), "driving_score": (0.0, 1.0)}  # what a mean of each can be: where a t
# interval of few seeds reaches past, it is cut there
TARGET = 15.0  # points: the success interval against raw that a ranking of the agents needs
DESIGN_NOTE = (f"What would narrow the success interval against raw to ±{TARGET:.0f} points (gazeattn.stats.design: "
               "the variance components of each comparison's seeds x episodes, method of moments, each counted once; "
               "a normal projection of how the design scales if they hold, for seeds drawn apart): the seed part "
               "falls with seeds alone, the episode and residual parts with episodes too. \"interval now\" is the "
               "t interval above (paired seeds where both are the same seeds); \"projected now\" the components' "
               "normal half-width at this design.")


def collect(episodes: Sequence[str | Path]) -> list[dict]:
    """The episode lines of episodes.jsonl files (or folders holding one); DataError for a missing one."""
    lines: list[dict] = []
    for p in map(Path, episodes):
        path = p / EPISODES if p.is_dir() else p
        if not path.is_file():
            raise DataError(path, f"no {EPISODES} (run `gazeattn drive` first)")
        lines += read_episodes(path)
    if not lines:
        raise DataError(", ".join(map(str, episodes)), "no episodes")
    return lines


def cells_of(lines: Sequence[Mapping]) -> list[tuple[str, str]]:
    """The (task, condition) cells the episodes cover, tasks and conditions in CoRL2017's order."""
    def rank(order: Sequence[str], name: str) -> tuple[int, str]:
        return (order.index(name) if name in order else len(order), name)

    cells = {(str(r["task"]), str(r["condition"])) for r in lines}
    return sorted(cells, key=lambda c: (rank(tuple(TASKS), c[0]), rank(CONDITION_ORDER, c[1])))


def _agent_rank(agent: str) -> tuple[int, str]:
    if agent == "blind":
        return (len(ORDER) + 1, agent)
    return (ORDER.index(agent) if agent in ORDER else len(ORDER), agent)


def seed_row(lines: Sequence[Mapping], cells: Sequence[tuple[str, str]]) -> dict[str, float]:
    """One agent seed's figures: success per cell (%, NaN where it drove none) and over all, route completion (%),
    driving score, km, and infractions by kind."""
    row: dict[str, float] = {}
    for task, cond in cells:
        mine = [r for r in lines if (r["task"], r["condition"]) == (task, cond)]
        row[f"success_{task}_{cond}"] = 100.0 * float(np.mean([r["success"] for r in mine])) if mine else math.nan
    row["success_rate"] = 100.0 * float(np.mean([r["success"] for r in lines]))
    row["route_completion"] = float(np.mean([r["route_completion"] for r in lines]))
    row["driving_score"] = float(np.mean([driving_score(r) for r in lines]))
    row["km"] = sum(float(r["distance"]) for r in lines) / 1000.0
    for kind in INFRACTIONS:
        row[kind] = float(sum(int(r["infractions"].get(kind, 0)) for r in lines))
    return row


def summarise(lines: Sequence[Mapping]) -> list[dict[str, object]]:
    """Table III's rows: per agent its seeds, episodes, mean and std over seeds of the seed figures, km and km per
    infraction of each kind (pooled)."""
    cells = cells_of(lines)
    metrics = [*(f"success_{t}_{c}" for t, c in cells), *SEED_METRICS]
    by_agent: dict[str, dict[object, list[Mapping]]] = {}
    for r in lines:
        by_agent.setdefault(str(r["agent"]), {}).setdefault(r.get("agent_seed"), []).append(r)
    table = []
    for agent in sorted(by_agent, key=_agent_rank):
        seeds = by_agent[agent]
        rows = [seed_row(seeds[s], cells) for s in sorted(seeds, key=lambda s: (s is None, str(s)))]
        entry: dict[str, object] = {"agent": agent, "seeds": len(rows),
                                    "seed_list": " ".join(str(s) for s in sorted(seeds, key=str) if s is not None),
                                    "episodes": sum(len(v) for v in seeds.values())}
        for m in metrics:
            values = np.array([r[m] for r in rows], np.float64)
            values = values[~np.isnan(values)]
            entry[f"{m}_mean"] = float(values.mean()) if len(values) else math.nan
            entry[f"{m}_std"] = float(values.std(ddof=1)) if len(values) > 1 else 0.0
        km = sum(r["km"] for r in rows)
        entry["km"] = km
        for kind in INFRACTIONS:
            n = sum(r[kind] for r in rows)
            entry[kind] = int(n)
            entry[f"km_per_{kind}"] = km / n if n else math.inf
        table.append(entry)
    return table


def _per_seed(lines: Sequence[Mapping], agent: str, value) -> list[list]:
    seeds: dict[object, list] = {}
    for r in lines:
        if r["agent"] == agent:
            seeds.setdefault(r.get("agent_seed"), []).append(value(r))
    return [seeds[s] for s in sorted(seeds, key=lambda s: (s is None, str(s)))]


def episode_items(lines: Sequence[Mapping], agent: str, metric: str) -> list[np.ndarray]:
    """An agent's per-episode values of `metric` (success_rate: 0 or 100; driving_score), one array per seed."""
    value = dict((m, f) for m, _, f in EPISODE_METRICS)[metric]
    return [np.array(v) for v in _per_seed(lines, agent, value)]


def same_episodes(lines: Sequence[Mapping], a: str, b: str) -> bool:
    """Whether every seed of agents a and b drove the same episodes (task, condition, pair) in the same order: then
    their comparison draws each episode for both sides together (`compare(..., paired=True)`)."""
    keys = _per_seed(lines, a, _episode_key) + _per_seed(lines, b, _episode_key)
    return bool(keys) and all(k == keys[0] for k in keys)


def same_seeds(lines: Sequence[Mapping], a: str, b: str) -> bool:
    """Whether agents a and b are the same seeds (each seed fixes a training order, so seed k of both trained on
    the same batches): then their comparison takes seed k of both together."""
    def seeds(agent: str) -> list[str]:
        return sorted({str(r.get("agent_seed")) for r in lines if r["agent"] == agent and r.get("agent_seed")
                       is not None})

    return bool(seeds(a)) and seeds(a) == seeds(b) and not any(
        r.get("agent_seed") is None for r in lines if r["agent"] in (a, b))


def _episode_key(r: Mapping) -> tuple:
    return r.get("task"), r.get("condition"), r.get("pair")


def _agent_interval(items: list[np.ndarray], crossed: bool, bounds: tuple[float, float]) -> Estimate:
    """One agent's mean with its 95% t interval, cut to the metric's `bounds`: crossed components where its seeds
    drove the same episodes, else the t of its seeds' means; one seed: its episodes alone (percentile bootstrap)."""
    if len(items) < 2:
        return group_mean_interval(items)
    if crossed and len(items[0]) >= 2:
        pivot = crossed_mean_pivot(np.stack(items))
    else:
        pivot = mean_pivot([float(np.mean(x)) for x in items])
    low, high = pivot.interval()
    return Estimate(pivot.estimate, max(low, bounds[0]), min(high, bounds[1]))


def intervals(lines: Sequence[Mapping]) -> dict[str, dict[str, Estimate]]:
    """Per agent, the mean of each of EPISODE_METRICS over seeds with its 95% interval (the crossed t where its
    seeds drove the same episodes, else the t of the seeds' means; the episodes of a one-seed agent alone)."""
    agents = sorted({str(r["agent"]) for r in lines}, key=_agent_rank)
    return {a: {m: _agent_interval(episode_items(lines, a, m), same_episodes(lines, a, a), RANGES[m])
                for m, _, _ in EPISODE_METRICS} for a in agents}


def comparisons(lines: Sequence[Mapping]) -> dict[str, dict[str, Comparison | str]]:
    """Each trained agent against raw on EPISODE_METRICS, "better than raw" (above): a Comparison, or why none
    (one seed on one side only)."""
    agents = sorted({str(r["agent"]) for r in lines}, key=_agent_rank)
    if REFERENCE not in agents:
        return {}
    out: dict[str, dict[str, Comparison | str]] = {}
    for agent in agents:
        if agent == REFERENCE or agent in BOUNDS:
            continue
        out[agent] = {}
        paired = same_episodes(lines, agent, REFERENCE)
        seeds = same_seeds(lines, agent, REFERENCE)
        for metric, _, _ in EPISODE_METRICS:
            a, b = episode_items(lines, agent, metric), episode_items(lines, REFERENCE, metric)
            if (len(a) == 1) != (len(b) == 1):
                out[agent][metric] = f"no interval: {len(a)} seed(s) of {agent}, {len(b)} of raw"
                continue
            out[agent][metric] = compare(f"{agent} vs raw {metric}", a, b, claim="above", higher_is_better=True,
                                         paired=paired, paired_seeds=seeds and len(a) >= 2, items="episodes",
                                         items_verdict=False)
    return out


def design_markdown(lines: Sequence[Mapping], versus: Mapping[str, Mapping[str, Comparison | str]] | None = None,
                    target: float = TARGET) -> str:
    """The design table: per trained agent against raw on success, the components (each sd the root of the two
    agents' mean component), the interval's half-width now, its projection at this design and the seeds per agent
    for ±`target` points at 1x, 2x and 4x the episodes per seed; "" where no agent has a crossed comparison (fewer
    than 2 seeds or episodes, or other episodes). `versus`: `comparisons(lines)`, if already computed."""
    versus = comparisons(lines) if versus is None else versus
    head = ["Agent vs raw", "seeds", "episodes per seed", "sd seeds (pts)", "sd episode difference (pts)",
            "sd residual (pts)", "interval now", "projected now",
            *(f"seeds for ±{target:.0f} at {k}x episodes" for k in (1, 2, 4))]
    rows = []
    for agent, against in versus.items():
        now = against["success_rate"]
        a, b = episode_items(lines, agent, "success_rate"), episode_items(lines, REFERENCE, "success_rate")
        if not isinstance(now, Comparison) or min(len(a), len(b), len(a[0])) < 2 or not same_episodes(
                lines, agent, REFERENCE):
            continue
        d = crossed_difference(a, b)
        seeds, episodes = min(len(a), len(b)), len(a[0])
        need = [seeds_for(d, target, k * episodes) for k in (1, 2, 4)]
        rows.append([agent, str(seeds), str(episodes), f"{math.sqrt((d.a.seed + d.b.seed) / 2):.1f}",
                     f"{math.sqrt(d.episode_difference):.1f}", f"{math.sqrt((d.a.residual + d.b.residual) / 2):.1f}",
                     f"±{(now.high - now.low) / 2:.1f}", f"±{d.halfwidth(seeds, episodes):.1f}",
                     *("never" if n is None else str(n) for n in need)])
    if not rows:
        return ""
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head),
                      *("| " + " | ".join(r) + " |" for r in rows)]) + "\n"


def _versus_cells(c: Comparison | str | None, digits: int) -> list[str]:
    if c is None:
        return ["—"] * 3
    if isinstance(c, str):
        return [c, "n/a", "n/a"]
    poi = f"{c.prob_improvement:.2f}" + (" (episodes)" if c.level == "items" else "")
    return [c.cell(relative=False, decimals=digits), poi, c.verdict]


def interval_markdown(table: Sequence[Mapping], estimates: Mapping[str, Mapping[str, Estimate]],
                      versus: Mapping[str, Mapping[str, Comparison | str]]) -> str:
    """The third table: success and driving score with 95% intervals, each trained agent against raw."""
    head = ["Agent", "seeds", "episodes", "success (%) [95%]", "driving score [95%]", "success vs raw (points)",
            "P(success > raw)", "better than raw (success)", "driving score vs raw", "P(score > raw)",
            "better than raw (score)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in table:
        agent = str(e["agent"])
        mine = versus.get(agent, {})
        cells = [agent, str(e["seeds"]), str(e["episodes"]), estimates[agent]["success_rate"].cell(0),
                 estimates[agent]["driving_score"].cell(2),
                 *_versus_cells(mine.get("success_rate"), 0), *_versus_cells(mine.get("driving_score"), 2)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _pm(entry: Mapping, metric: str, digits: int) -> str:
    mean, std = float(entry[f"{metric}_mean"]), float(entry[f"{metric}_std"])
    return "n/a" if math.isnan(mean) else f"{mean:.{digits}f} ± {std:.{digits}f}"


def _km(value: float) -> str:
    return "∞" if math.isinf(value) else f"{value:.3f}"


def markdown(table: Sequence[Mapping], cells: Sequence[tuple[str, str]]) -> str:
    """Table III as two Markdown tables: success rate per task and condition; completion, score, km per infraction."""
    head = ["Agent", "seeds", *(f"{t} / {c}" for t, c in cells)]
    lines = ["Success rate (%) per task / condition", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in table:
        lines.append("| " + " | ".join([str(e["agent"]), str(e["seeds"]),
                                        *(_pm(e, f"success_{t}_{c}", 0) for t, c in cells)]) + " |")
    head = ["Agent", "seeds", "episodes", "success (%)", "route completion (%)", "driving score", "km",
            *(f"km / {k}" for k in INFRACTIONS)]
    lines += ["", "All episodes: route completion, the leaderboard's driving score, km per infraction (pooled over "
              "seeds; ∞: none)", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in table:
        cells_ = [str(e["agent"]), str(e["seeds"]), str(e["episodes"]), _pm(e, "success_rate", 0),
                  _pm(e, "route_completion", 1), _pm(e, "driving_score", 2), f"{float(e['km']):.2f}",
                  *(_km(float(e[f"km_per_{k}"])) for k in INFRACTIONS)]
        lines.append("| " + " | ".join(cells_) + " |")
    return "\n".join(lines) + "\n"


INTERVAL_NOTE = (
    "Success rate and driving score with 95% intervals (the t interval over seeds: where an agent's seeds drove the "
    "same episodes, its variance from the seeds x episodes components, each once; a one-seed agent: the percentile "
    "bootstrap of its episodes alone, which hold no seed-to-seed spread), and each "
    "trained agent against raw: the difference of means and its interval, P(improvement) over seeds (over episodes "
    "where each side has one seed), and the verdict on \"better than raw\" (gazeattn.stats.verdicts, claim above). "
    "Against raw the interval is a t interval over seeds: where every seed of both drove the same episodes, the "
    "crossed design's (its variance from the seeds x episodes components, each counted once: a route hard for both "
    "counts on both alike), paired by seed where both agents are the same seeds; fewer than 3 seeds a side: \"too "
    "few seeds\" (docs/statistics.md). P(improvement): rliable's definition, re-implemented "
    "(gazeattn.stats.improvement; rliable is not a dependency). "
    "The expert and the image-blind agent are the bounds, not compared."
)


def write_table(lines: Sequence[Mapping], out: str | Path) -> str:
    """Write Table III of the episodes as `out` (Markdown: the two tables of mean ± std, then the intervals and
    the comparisons against raw) and its CSV beside it (atomically); the Markdown."""
    table, cells = summarise(lines), cells_of(lines)
    estimates, versus = intervals(lines), comparisons(lines)
    text = ("Table III: closed-loop driving, CoRL2017 suite in the synthetic world (mean ± std over seeds)\n\n"
            + markdown(table, cells) + "\n" + INTERVAL_NOTE + "\n\n" + interval_markdown(table, estimates, versus)
            + (f"\n{DESIGN_NOTE}\n\n{design}" if (design := design_markdown(lines, versus)) else "")
            + "\n" + FAILURE_NOTE + "\n\n" + failure_markdown(lines, [str(e["agent"]) for e in table]))
    out = Path(out)
    with atomic_path(out) as tmp:
        tmp.write_text(text)
    rows = [{**e, **_csv_intervals(estimates[str(e["agent"])], versus.get(str(e["agent"]), {}))} for e in table]
    with atomic_path(out.with_suffix(".csv")) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return text


def _csv_intervals(estimates: Mapping[str, Estimate], versus: Mapping[str, Comparison | str]) -> dict[str, object]:
    """The CSV's interval columns: each metric's 95% bounds, and against raw its difference, bounds and verdict."""
    out: dict[str, object] = {}
    for metric, _, _ in EPISODE_METRICS:
        out[f"{metric}_low"], out[f"{metric}_high"] = estimates[metric].low, estimates[metric].high
        c = versus.get(metric)
        known = isinstance(c, Comparison)
        out.update({f"{metric}_vs_raw": c.diff if known else "", f"{metric}_vs_raw_low": c.low if known else "",
                    f"{metric}_vs_raw_high": c.high if known else "",
                    f"{metric}_verdict_vs_raw": c.verdict if known else ""})
    return out


def table3(episodes: list[Path] | None = None, out: Path = Path("reports/table3.md")) -> str:
    """Table III of `gazeattn drive` results into `out` (.md and .csv): per agent, mean ± std over seeds.

    Args:
        episodes: episodes.jsonl files, or the drive's out folders holding one.
        out: the Markdown file to write; the CSV goes beside it with the suffix .csv.
    """
    ownership.folder_for(out, "gazeattn table3")
    if not episodes:
        raise DataError("episodes", "give at least one episodes.jsonl or drive folder")
    text = write_table(collect(episodes), out)
    print(text, end="")
    return text
