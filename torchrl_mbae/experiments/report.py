"""The results report, regenerated from the committed curves: ``python -m torchrl_mbae.experiments.report``.

A report file (``docs/results/report.yaml``) lists the sections, each a task run under a protocol
(:mod:`torchrl_mbae.experiments.protocol`) from one stated commit::

    document: ../results.md            # the page whose marked blocks the report rewrites
    headline: ../../README.md          # optional: a page whose <!-- report:headline --> block gets one line a task
    sections:
      particle10d:
        title: 10-D particle world
        protocol: particle10d_protocol/protocol.yaml
        commit: c5a4ca9...             # every reported run must have run this commit, on a clean tree
                                       # (null: not run yet; the section then shows its search and command)
        reference_frames: 500000       # the reference code's own budget
        random_return: -182.4          # random actions: a baseline at or below it makes "not tested"
        reference: {return: -3.7, label: proportional controller}
    screens:                             # optional: screens of variants, before a protocol confirms one
      particle10d_screen:
        title: Remedies on the 10-D particle world
        protocol: particle10d_screen/protocol.yaml   # one setting, no held-out seeds
        commit: a1eb5a3...
        baselines: [cacla, cacla_mbae]   # every other variant's P is given against each of these
        random_return: -182.4

For each section it reads the held-out curves and the tuning selection, checks every run's
``provenance.json`` (a run with no record, a dirty tree, mixed code or another commit is refused with
one line naming it), computes the three arms' IQMs and the three comparisons' probabilities of
improvement with :func:`~torchrl_mbae.experiments.statistics.verdict`, draws the held-out curves, and
rewrites the blocks between ``<!-- report:<section> -->`` and ``<!-- /report:<section> -->`` and the
summary table between ``<!-- report:summary -->`` and ``<!-- /report:summary -->`` in the document,
and the one-line-a-task ``headline`` block of the README. A screen's block, ``<!-- report:<screen> -->``, gets
each variant's final and early IQMs on the screen's seeds and its P against each baseline, with its verdict.
Everything outside the blocks is left as it is. A block whose inputs (its entry, protocol, curves, run records,
selection, ``--reps`` and this code) are unchanged since its last ``report.json`` reuses that file.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from torchrl_mbae.experiments import plot_curves, statistics
from torchrl_mbae.experiments.plot_curves import plot
from torchrl_mbae.experiments.protocol import Protocol, load_protocol, provenance_beside
from torchrl_mbae.experiments.statistics import (
    early_scores,
    final_scores,
    iqm,
    iqm_with_ci,
    mean_curve_ci,
    probability_of_improvement_with_ci,
    read_curve_csv,
    stack_runs,
    verdict,
)
from torchrl_mbae.pipeline.provenance import run_commit

__all__ = ["ReportError", "COMPARISONS", "section_report", "screen_report", "replace_block", "main"]

#: What each comparison isolates: (name, arm, baseline).
COMPARISONS = (
    ("the nudge", "cacla_mbae", "cacla_models"),
    ("the whole method", "cacla_mbae", "cacla"),
    ("the models and DYNA", "cacla_models", "cacla"),
)
ARMS = ("cacla", "cacla_models", "cacla_mbae")
DEFAULT_REPORT = Path("docs") / "results" / "report.yaml"


class ReportError(ValueError):
    """A report that cannot be made as stated: a refused run, a missing block."""


@dataclass(frozen=True)
class _Section:
    name: str
    title: str
    protocol_path: Path
    commit: str | None
    reference_frames: int | None
    random_return: float | None
    reference: dict | None


@dataclass(frozen=True)
class _Screen:
    name: str
    title: str
    protocol_path: Path
    commit: str | None
    baselines: tuple[str, ...]
    random_return: float | None


def _checked_run(curve: Path, commit: str) -> tuple[np.ndarray, np.ndarray]:
    """The curve, if its provenance says that it ran ``commit`` on a clean tree; else :class:`ReportError`."""
    record = provenance_beside(curve)
    if not record.is_file():
        raise ReportError(f"{curve}: no {record.name} beside it: the code it ran is unknown, so it is not reported")
    ran = run_commit(json.loads(record.read_text())["segments"])
    if ran is None:
        raise ReportError(f"{curve}: {record.name} names no single commit on a clean tree: it is not reported")
    if not (ran.startswith(commit) or commit.startswith(ran)):
        raise ReportError(f"{curve}: ran {ran[:12]}, the section states {commit[:12]}: it is not reported")
    return read_curve_csv(curve)


def _landed(curves_dir: Path, arm: str, seeds: tuple[int, ...], commit: str) -> dict[int, tuple]:
    runs = {}
    for seed in seeds:
        path = curves_dir / f"{arm}_seed{seed}.csv"
        if path.is_file():
            runs[seed] = _checked_run(path, commit)
    return runs


def _early_up_to(protocol: Protocol, path: Path) -> int:
    if protocol.early_up_to is None:
        raise ReportError(f"{path}: no early_up_to: the learning-speed score needs its frame, fixed before the runs")
    return int(protocol.early_up_to)


def _interval(values: tuple[float, float, float], digits: int = 1) -> str:
    point, low, high = values
    return f"{point:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


@dataclass(frozen=True)
class _Scores:
    """The arms' stacked runs, their final and early scores, and those scores' IQMs with CIs."""

    stacked: dict[str, tuple[np.ndarray, np.ndarray]]
    finals: dict[str, np.ndarray]
    early: dict[str, np.ndarray]
    final_iqms: dict[str, tuple[float, float, float]]
    early_iqms: dict[str, tuple[float, float, float]]

    @classmethod
    def of(cls, runs: dict[str, dict[int, tuple]], protocol: Protocol, protocol_path: Path, *, reps: int) -> _Scores:
        stacked = {arm: stack_runs(arm_runs) for arm, arm_runs in runs.items()}
        finals = {arm: final_scores(returns, last_k=protocol.last_k) for arm, (_, returns) in stacked.items()}
        up_to = _early_up_to(protocol, protocol_path)
        early = {arm: early_scores(f, returns, up_to=up_to) for arm, (f, returns) in stacked.items()}
        return cls(stacked, finals, early, iqm_with_ci(finals, reps=reps), iqm_with_ci(early, reps=reps))

    @property
    def frames(self) -> int:
        return int(next(iter(self.stacked.values()))[0][-1])

    def row(self, arm: str) -> dict:
        return {"final_scores": self.finals[arm].tolist(), "final_iqm": list(self.final_iqms[arm]),
                "early_scores": self.early[arm].tolist(), "early_iqm": list(self.early_iqms[arm])}

    def comparison(self, name: str, arm: str, baseline: str, random_return: float | None, *, reps: int) -> dict:
        """``arm`` against ``baseline``: P(final better) and P(early better) with their CIs and verdicts."""
        learns = random_return is None or self.final_iqms[baseline][0] > random_return
        final_p = probability_of_improvement_with_ci(self.finals[arm], self.finals[baseline], reps=reps)
        early_p = probability_of_improvement_with_ci(self.early[arm], self.early[baseline], reps=reps)
        runs = (len(self.finals[arm]), len(self.finals[baseline]))
        return {
            "name": name, "arm": arm, "baseline": baseline, "baseline_learns": learns,
            "final_p": list(final_p), "early_p": list(early_p),
            "final_verdict": verdict(final_p, baseline_learns=learns, runs=runs),
            "early_verdict": verdict(early_p, baseline_learns=learns, runs=runs),
        }


def section_report(section: _Section, protocol: Protocol, out: Path, *, reps: int = 10_000) -> dict:
    """The statistics of one section, every run checked; writes ``report.json`` and the picture into ``out``."""
    if section.commit is None:
        return {"title": section.title, "commit": None, "protocol": protocol.name, "complete": False,
                "heldout_seeds": list(protocol.heldout_seeds), "reference_frames": section.reference_frames}
    tuning = {}
    for setting in protocol.settings:
        for arm in protocol.arms:
            runs = _landed(out / "tuning" / setting / "curves", arm, protocol.tuning_seeds, section.commit)
            if runs:
                _, returns = stack_runs(runs)
                tuning.setdefault(setting, {})[arm] = {
                    "seeds": len(runs), "iqm": iqm(final_scores(returns, last_k=protocol.last_k))}
    selection_path = out / "selection.json"
    selection = json.loads(selection_path.read_text()) if selection_path.is_file() else {}
    heldout = {arm: _landed(out / "heldout" / "curves", arm, protocol.heldout_seeds, section.commit)
               for arm in protocol.arms}
    complete = all(len(heldout[arm]) == len(protocol.heldout_seeds) for arm in protocol.arms)
    report = {
        "title": section.title, "commit": section.commit, "protocol": protocol.name,
        "frames": None, "reference_frames": section.reference_frames,
        "heldout_seeds": list(protocol.heldout_seeds), "landed": {arm: sorted(heldout[arm]) for arm in heldout},
        "complete": complete, "selection": selection, "tuning": tuning, "arms": {}, "comparisons": [],
    }
    if not complete:
        return report
    scores = _Scores.of(heldout, protocol, section.protocol_path, reps=reps)
    report["frames"] = scores.frames
    for arm, (arm_frames, returns) in scores.stacked.items():
        # still rising: each run's final score against its score two thirds of the way in, mean and t-interval
        middle = np.searchsorted(arm_frames, arm_frames[-1] * 2 // 3, side="right")
        earlier = returns[:, max(middle - protocol.last_k, 0):middle].mean(1)
        rise_mean, rise_low, rise_high = mean_curve_ci((scores.finals[arm] - earlier).reshape(-1, 1))
        report["arms"][arm] = {
            **scores.row(arm),
            "rise": [float(rise_mean[0]), float(rise_low[0]), float(rise_high[0])],
            "rise_from_frame": int(arm_frames[middle - 1]),
        }
    for name, arm, baseline in COMPARISONS:
        if arm in scores.finals and baseline in scores.finals:
            report["comparisons"].append(scores.comparison(name, arm, baseline, section.random_return, reps=reps))
    reference = section.reference or {}
    plot(heldout, out / "learning_curves.png", title=f"{section.title}: held-out seeds, each arm at its tuned setting",
         reference=reference.get("return"), reference_label=reference.get("label", "reference"),
         ylabel=_scalar_label(protocol))
    return report


def screen_report(screen: _Screen, protocol: Protocol, out: Path, *, reps: int = 10_000) -> dict:
    """The statistics of a screen (one setting, no held-out seeds): each variant's IQMs on the screen's seeds
    and its P against each baseline, every run checked; writes ``report.json`` and the picture into ``out``."""
    if len(protocol.settings) != 1 or protocol.heldout_seeds:
        raise ReportError(f"{screen.protocol_path}: a screen's protocol has one setting and no held-out seeds")
    unknown = [baseline for baseline in screen.baselines if baseline not in protocol.arms]
    if unknown:
        raise ReportError(f"{screen.protocol_path}: baselines {unknown} are not arms of the screen: "
                          f"they are {list(protocol.arms)}")
    (setting,) = protocol.settings
    seeds = protocol.tuning_seeds
    report = {"title": screen.title, "commit": screen.commit, "protocol": protocol.name, "setting": setting,
              "seeds": list(seeds), "frames": None, "landed": {}, "arms": {}, "comparisons": []}
    if screen.commit is None:
        return report
    runs = {arm: _landed(out / "tuning" / setting / "curves", arm, seeds, screen.commit) for arm in protocol.arms}
    report["landed"] = {arm: sorted(arm_runs) for arm, arm_runs in runs.items()}
    complete = {arm: arm_runs for arm, arm_runs in runs.items() if len(arm_runs) == len(seeds)}
    if not complete:
        return report
    scores = _Scores.of(complete, protocol, screen.protocol_path, reps=reps)
    report["frames"] = scores.frames
    report["arms"] = {arm: scores.row(arm) for arm in scores.finals}
    for baseline in screen.baselines:
        for arm in scores.finals:
            if baseline in scores.finals and arm != baseline:
                report["comparisons"].append(
                    scores.comparison(f"{arm} against {baseline}", arm, baseline, screen.random_return, reps=reps))
    plot(complete, out / "learning_curves.png", title=f"{screen.title}: {len(seeds)} seeds a variant",
         ylabel=_scalar_label(protocol))
    return report


def _budget(report: dict) -> str:
    if report["frames"] is None:
        return "—"
    text = f"{report['frames'] // 1000}k"
    if report["reference_frames"]:
        text += f" ({report['frames'] / report['reference_frames']:.0%} of the reference's)"
    return text


def summary_rows(name: str, report: dict) -> list[str]:
    """The summary table's row for a section: the three arms' IQMs and the two headline comparisons."""
    link = f"[{report['title']}](#{name})"
    if report["commit"] is None:
        return [f"| {link} | not run yet under the protocol |" + " |" * 6]
    if not report["complete"]:
        landed = ", ".join(f"{arm} {len(seeds)}" for arm, seeds in report["landed"].items())
        return [f"| {link} | running: held-out seeds landed {landed} of {len(report['heldout_seeds'])} |"
                + " |" * 6]
    cells = [link, _budget(report), str(len(report["heldout_seeds"]))]
    cells += [_interval(report["arms"][arm]["final_iqm"]) for arm in ARMS]
    for comparison in report["comparisons"][:2]:
        cells.append(f"{_interval(comparison['final_p'], 2)}: **{comparison['final_verdict']}**")
    return ["| " + " | ".join(cells) + " |"]


def headline(report: dict) -> str | None:
    """One line for the README: the best-tuned arms' comparison on a task, or that it is still running."""
    if report["commit"] is None:
        return None
    if not report["complete"]:
        landed = min(len(seeds) for seeds in report["landed"].values())
        return (f"- {report['title']}: the three-arm comparison is still running ({landed} of "
                f"{len(report['heldout_seeds'])} held-out seeds landed in every arm).")
    iqms = ", ".join(f"`{arm}` {_interval(report['arms'][arm]['final_iqm'])}" for arm in ARMS)
    nudge, method = report["comparisons"][:2]
    return (f"- {report['title']} ({_budget(report)}, {len(report['heldout_seeds'])} held-out seeds, each arm at "
            f"its own tuned setting): the nudge **{nudge['final_verdict']}** (P {_interval(nudge['final_p'], 2)}), "
            f"the whole method **{method['final_verdict']}** (P {_interval(method['final_p'], 2)}); "
            f"final IQM {iqms}.")


SUMMARY_HEADER = [
    "| task | budget | held-out seeds | IQM `cacla` | IQM `cacla_models` | IQM `cacla_mbae` "
    "| the nudge: P(`cacla_mbae` > `cacla_models`) | the whole method: P(`cacla_mbae` > `cacla`) |",
    "|---|---|---|---|---|---|---|---|",
]


_SCALAR_LABELS = {"reward": "eval return", "terminated": "share of eval episodes ended by termination"}


def _scored_by(protocol: Protocol) -> str:
    """What the report says of a protocol that scores its runs by another evaluation scalar than the return."""
    if protocol.scalar == "reward":
        return ""
    return f" Scores are each evaluation's `eval/{protocol.scalar}` (the {_scalar_label(protocol)})."


def _scalar_label(protocol: Protocol) -> str:
    return _SCALAR_LABELS.get(protocol.scalar, f"eval {protocol.scalar}")


def _batching(protocol: Protocol) -> str:
    """What the report says of runs that trained as seed batches (the protocol's ``seeds_per_run``)."""
    if protocol.seeds_per_run == 1:
        return ""
    return (f" Each arm's consecutive seeds train as one process of at most {protocol.seeds_per_run} "
            f"(`num_seeds`, a seed batch: [guide.md](guide.md), \"Many seeds in one process\").")


def _protocol_command(folder: str) -> str:
    return f"python -m torchrl_mbae.experiments.protocol docs/{folder}/protocol.yaml --runs <runs> --jobs 2 --commit"


def section_markdown(report: dict, protocol: Protocol, folder: str) -> str:
    """The generated part of a task's section: the search and the pick, the held-out table, the comparisons.

    ``folder``: the protocol's folder, relative to the document, for the links.
    """
    command = _protocol_command(folder)
    if report["commit"] is None:
        searched = "; ".join(f"`{setting}` ({' '.join(f'`{o}`' for o in overrides) or 'no overrides'})"
                             for setting, overrides in protocol.settings.items())
        return (f"Not run yet under the protocol [`{folder}/protocol.yaml`]({folder}/protocol.yaml): "
                f"{len(protocol.arms)} arms, each searched over {searched} on tuning seeds "
                f"{', '.join(map(str, protocol.tuning_seeds))}, then {len(protocol.heldout_seeds)} held-out seeds."
                f"{_scored_by(protocol)}{_batching(protocol)} It runs with `{command}`.\n")
    lines = [f"Code: every run below ran commit `{report['commit'][:12]}` on a clean checkout (its "
             f"`provenance.json`, checked by the report). Protocol: [`{folder}/protocol.yaml`]({folder}/protocol.yaml); "
             f"raw curves: `{folder}/tuning/*/curves/`, `{folder}/heldout/curves/`.{_scored_by(protocol)}{_batching(protocol)} The runs "
             f"resume and finish with `{command}`.", ""]
    lines += ["**The search** (final-score IQM on tuning seeds "
              f"{', '.join(map(str, protocol.tuning_seeds))}; the pick in bold):", "",
              "| setting | overrides | " + " | ".join(f"`{arm}`" for arm in protocol.arms) + " |",
              "|---|---|" + "---|" * len(protocol.arms)]
    for setting, overrides in protocol.settings.items():
        cells = [f"`{setting}`", " ".join(f"`{o}`" for o in overrides) or "—"]
        for arm in protocol.arms:
            entry = report["tuning"].get(setting, {}).get(arm)
            text = "—" if entry is None else f"{entry['iqm']:.1f}" + (
                "" if entry["seeds"] == len(protocol.tuning_seeds) else f" ({entry['seeds']} of {len(protocol.tuning_seeds)} seeds)")
            if report["selection"].get(arm, {}).get("setting") == setting:
                text = f"**{text}**"
            cells.append(text)
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    if not report["complete"]:
        landed = "; ".join(f"`{arm}`: {seeds or 'none'}" for arm, seeds in report["landed"].items())
        lines += [f"**Held-out seeds** {protocol.heldout_seeds[0]}–{protocol.heldout_seeds[-1]}: still running "
                  f"(landed: {landed}). No held-out statistic is reported until every arm has every seed.", ""]
        return "\n".join(lines)
    lines += [f"**Held-out seeds** {protocol.heldout_seeds[0]}–{protocol.heldout_seeds[-1]}, {_budget(report)} "
              f"(final score: the mean of the last {protocol.last_k} evaluations; early score: the mean evaluation "
              f"up to {protocol.early_up_to:,} frames):", "",
              "| arm | setting | final IQM [95 % CI] | early IQM [95 % CI] | final − score at "
              f"{next(iter(report['arms'].values()))['rise_from_frame']:,} frames (mean [95 % t-CI]) |",
              "|---|---|---|---|---|"]
    for arm in protocol.arms:
        row = report["arms"][arm]
        lines.append(f"| `{arm}` | `{report['selection'][arm]['setting']}` | {_interval(row['final_iqm'])} "
                     f"| {_interval(row['early_iqm'])} | {_interval(row['rise'])} |")
    lines += ["", "| comparison | P(final better) [95 % CI] | verdict | P(early better) [95 % CI] | verdict |",
              "|---|---|---|---|---|"]
    for comparison in report["comparisons"]:
        lines.append(f"| {comparison['name']}: `{comparison['arm']}` against `{comparison['baseline']}` "
                     f"| {_interval(comparison['final_p'], 2)} | **{comparison['final_verdict']}** "
                     f"| {_interval(comparison['early_p'], 2)} | **{comparison['early_verdict']}** |")
    lines += ["", f"![{report['title']}]({folder}/learning_curves.png)", ""]
    return "\n".join(lines)


def screen_markdown(report: dict, protocol: Protocol, folder: str, baselines: tuple[str, ...]) -> str:
    """The generated part of a screen: each variant's overrides, IQMs and P against each baseline."""
    (setting,) = protocol.settings
    common = " ".join(f"`{o}`" for o in (*protocol.common, *protocol.settings[setting]))
    seeds = ", ".join(map(str, protocol.tuning_seeds))
    intro = (f"Protocol: [`{folder}/protocol.yaml`]({folder}/protocol.yaml), every variant with {common}, on seeds "
             f"{seeds}.{_scored_by(protocol)}{_batching(protocol)} The runs resume and finish with "
             f"`{_protocol_command(folder)}`.")
    if report["commit"] is None:
        return f"Not run yet. {intro}\n"
    lines = [f"Code: every run below ran commit `{report['commit'][:12]}` on a clean checkout (its "
             f"`provenance.json`, checked by the report); raw curves: `{folder}/tuning/{setting}/curves/`. {intro}", ""]
    header = "| variant | overrides | final IQM [95 % CI] | early IQM [95 % CI] |"
    header += "".join(f" P(final better than `{baseline}`) [95 % CI]: verdict |" for baseline in baselines)
    lines += [header, "|---|---|---|---|" + "---|" * len(baselines)]
    comparisons = {(c["arm"], c["baseline"]): c for c in report["comparisons"]}
    for arm, overrides in protocol.arms.items():
        cells = [f"`{arm}`", " ".join(f"`{o}`" for o in overrides) or "—"]
        row = report["arms"].get(arm)
        if row is None:
            landed = report["landed"].get(arm) or "none"
            cells += [f"running (seeds landed: {landed})", "", *([""] * len(baselines))]
        else:
            # a share of episodes (eval/terminated) needs its second digit: 0.12 is not 0.16
            digits = 2 if protocol.scalar == "terminated" else 1
            cells += [_interval(row["final_iqm"], digits), _interval(row["early_iqm"], digits)]
            for baseline in baselines:
                comparison = comparisons.get((arm, baseline))
                cells.append("—" if comparison is None else
                             f"{_interval(comparison['final_p'], 2)}: **{comparison['final_verdict']}**")
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    if report["arms"]:
        lines += [f"![{report['title']}]({folder}/learning_curves.png)", ""]
    return "\n".join(lines)


def replace_block(text: str, name: str, content: str) -> str:
    """``text`` with the block between ``<!-- report:name -->`` and ``<!-- /report:name -->`` set to ``content``.

    Examples:
        >>> replace_block("a\\n<!-- report:x -->\\nold\\n<!-- /report:x -->\\nb", "x", "new")
        'a\\n<!-- report:x -->\\nnew\\n<!-- /report:x -->\\nb'
    """
    pattern = re.compile(rf"(<!-- report:{re.escape(name)} -->\n).*?(<!-- /report:{re.escape(name)} -->)", re.S)
    if not pattern.search(text):
        raise ReportError(f"no block <!-- report:{name} --> ... <!-- /report:{name} --> in the document")
    return pattern.sub(lambda match: match[1] + content.strip("\n") + "\n" + match[2], text, count=1)


def _sections(report_path: Path) -> tuple[Path, Path | None, list[_Section], list[_Screen]]:
    data = yaml.safe_load(report_path.read_text())
    base = report_path.parent
    sections = [
        _Section(name=name, title=entry["title"], protocol_path=base / entry["protocol"],
                 commit=None if entry.get("commit") is None else str(entry["commit"]),
                 reference_frames=entry.get("reference_frames"), random_return=entry.get("random_return"),
                 reference=entry.get("reference"))
        for name, entry in data["sections"].items()
    ]
    screens = [
        _Screen(name=name, title=entry["title"], protocol_path=base / entry["protocol"],
                commit=None if entry.get("commit") is None else str(entry["commit"]),
                baselines=tuple(entry.get("baselines", ())), random_return=entry.get("random_return"))
        for name, entry in (data.get("screens") or {}).items()
    ]
    readme = base / data["headline"] if data.get("headline") else None
    return base / data["document"], readme, sections, screens


def _inputs_digest(entry: _Section | _Screen, reps: int) -> str:
    """A digest of everything a block's statistics are computed from: its report entry, its protocol, the
    bootstrap replications, every committed curve, run record and selection under its folder, and the code that
    computes them. The same digest means the same ``report.json``."""
    digest = hashlib.sha256()
    fields = {field: value for field, value in vars(entry).items() if field != "protocol_path"}
    digest.update(json.dumps(fields, sort_keys=True, default=str).encode())
    digest.update(entry.protocol_path.read_bytes())
    digest.update(str(reps).encode())
    for module in (__file__, statistics.__file__, plot_curves.__file__):
        digest.update(Path(module).read_bytes())
    out = entry.protocol_path.parent
    for path in sorted(out.rglob("*")):
        if path.is_file() and (path.parent.name == "curves" or path.name == "selection.json"):
            digest.update(path.relative_to(out).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def _regenerate(text: str, entry: _Section | _Screen, document: Path, report_of, markdown_of, *,
                reps: int) -> tuple[str, dict]:
    """``text`` with ``entry``'s block rewritten from ``report_of(protocol, out)``'s statistics, which also go to
    ``<out>/report.json``; and those statistics. When nothing they are computed from changed since the last
    ``report.json`` (and its picture is there), that file is reused: the bootstraps are the report's cost."""
    protocol = load_protocol(entry.protocol_path)
    out = entry.protocol_path.parent
    inputs = _inputs_digest(entry, reps)
    saved = out / "report.json"
    report = json.loads(saved.read_text()) if saved.is_file() else {}
    pictured = report.get("frames") is None or (out / "learning_curves.png").is_file()
    if report.get("inputs") != inputs or not pictured:
        report = {**report_of(protocol, out), "inputs": inputs}
        saved.write_text(json.dumps(report, indent=2) + "\n")
    folder = os.path.relpath(out, document.parent)
    return replace_block(text, entry.name, markdown_of(report, protocol, folder)), report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("report", type=Path, nargs="?", default=DEFAULT_REPORT, help="the report file")
    parser.add_argument("--reps", type=int, default=10_000, help="bootstrap replications")
    args = parser.parse_args(argv)
    try:
        document, readme, sections, screens = _sections(args.report)
        text = document.read_text()
        readme_text = readme.read_text() if readme is not None else None
        rows, headlines = [], []
        for section in sections:
            text, report = _regenerate(
                text, section, document,
                lambda protocol, out: section_report(section, protocol, out, reps=args.reps), section_markdown,
                reps=args.reps)
            rows += summary_rows(section.name, report)
            headlines += [line for line in [headline(report)] if line is not None]
        for screen in screens:
            text, _ = _regenerate(
                text, screen, document,
                lambda protocol, out: screen_report(screen, protocol, out, reps=args.reps),
                lambda report, protocol, folder: screen_markdown(report, protocol, folder, screen.baselines),
                reps=args.reps)
        text = replace_block(text, "summary", "\n".join([*SUMMARY_HEADER, *rows]))
        if readme_text is not None:
            readme_text = replace_block(readme_text, "headline", "\n".join(headlines))
    except (ReportError, ValueError, OSError) as error:
        print(f"report: {error}", file=sys.stderr)
        return 1
    document.write_text(text)
    if readme is not None:
        readme.write_text(readme_text)
    print(f"wrote {os.path.relpath(document)} ({len(sections)} sections, {len(screens)} screens)"
          + (f" and the headline of {os.path.relpath(readme)}" if readme else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
