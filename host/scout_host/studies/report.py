"""A case's output: a Markdown table (ours beside the study's number, and the difference),
results.json keyed by the table's rows, and figures like the study's."""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Row:
    key: str                       # results.json key
    label: str                     # what the row measures
    ours: float | str | None
    unit: str = ""
    study: float | None = None     # the study's number (None: the study gives none)
    study_text: str = ""           # how the study states it ("< 2", "~0.9", "joint 3")
    note: str = ""
    digits: int = 3

    def diff(self):
        if isinstance(self.ours, (int, float)) and self.study is not None and self.ours is not None:
            d = float(self.ours) - self.study
            pct = 100.0 * d / self.study if self.study else None
            return d, pct
        return None, None

    def cells(self) -> list[str]:
        st = self.study_text or ("" if self.study is None else _fmt(self.study, self.digits))
        d, pct = self.diff()
        if st.startswith("<") and isinstance(self.ours, (int, float)) and self.study is not None:
            dtxt = "within" if self.ours < self.study else f"{_fmt(d, self.digits)} above"
        elif d is None:
            dtxt = "" if not self.study_text or not isinstance(self.ours, str) else (
                "same" if self.ours.split()[:2] == self.study_text.split()[:2] else "differs")
        else:
            dtxt = f"{d:+.{self.digits}g}" + ("" if pct is None else
                                             f" ({pct:+.1f} %)" if abs(pct) < 10 else f" ({pct:+.0f} %)")
        ours = _fmt(self.ours, self.digits) if not isinstance(self.ours, str) else self.ours
        numeric = re.match(r"^[<>~]?\s*[-+]?\.?\d", st) is not None
        return [self.label, (f"{st} {self.unit}".strip() if numeric else st) if st else "—",
                f"{ours} {self.unit}".strip(), dtxt or "—", self.note]

    def as_json(self) -> dict:
        d, pct = self.diff()
        return {"label": self.label, "ours": _plain(self.ours), "study": self.study,
                "study_text": self.study_text, "unit": self.unit, "difference": d,
                "difference_pct": pct, "note": self.note}


def _fmt(v, digits=3) -> str:
    if v is None:
        return "—"
    if isinstance(v, str):
        return v
    if v == 0 or (1e-3 <= abs(v) < 1e5):
        return f"{v:.{digits}g}" if abs(v) < 1 else f"{v:.{max(digits, len(str(int(abs(v)))))}g}"
    return f"{v:.{digits}e}"


def _plain(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v


@dataclass
class CaseResult:
    name: str
    title: str
    rows: list
    notes: list = field(default_factory=list)       # paragraphs under the table
    details: dict = field(default_factory=dict)     # everything else measured (into results.json)
    figures: list = field(default_factory=list)     # file names written into the output dir
    seconds: float = 0.0

    def markdown(self) -> str:
        head = ["quantity", "study", "ours", "difference", "note"]
        lines = [f"# {self.title}", "", f"Case `{self.name}` (`scout-host study {self.name}`), "
                 f"wall time {self.seconds:.1f} s.", "",
                 "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in self.rows:
            lines.append("| " + " | ".join(c.replace("|", "\\|") for c in r.cells()) + " |")
        if self.notes:
            lines += ["", "Notes:", ""] + [f"- {n}" for n in self.notes]
        if self.figures:
            lines += ["", "Figures: " + ", ".join(f"[{f}]({f})" for f in self.figures)]
        return "\n".join(lines) + "\n"

    def as_json(self) -> dict:
        return {"case": self.name, "title": self.title, "wall_time_s": self.seconds,
                "rows": {r.key: r.as_json() for r in self.rows}, "notes": self.notes,
                "details": _jsonable(self.details), "figures": self.figures}

    def write(self, out: Path) -> list[Path]:
        out.mkdir(parents=True, exist_ok=True)
        md, js = out / "table.md", out / "results.json"
        md.write_text(self.markdown())
        js.write_text(json.dumps(self.as_json(), indent=2, allow_nan=False, default=_plain) + "\n")
        return [md, js] + [out / f for f in self.figures]


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return x


# --- figures ---------------------------------------------------------------------------------

def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_runs(runs: dict, path: Path, title: str, joints_label="u") -> None:
    """The study's figure set for one or more runs: end-effector error per arm, joint torques
    with their DC-motor bounds, and (cooperative runs) the internal squeeze force."""
    plt = _plt()
    coop = any(r.loads is not None and r.loads.u_ff is not None for r in runs.values())
    narm = max(len(r.arms) for r in runs.values())
    ncol = narm + (1 if coop else 0)
    fig, ax = plt.subplots(2, ncol + 1, figsize=(4.2 * (ncol + 1), 6.5), squeeze=False)
    for ci, (label, res) in enumerate(runs.items()):
        ls = ["-", "--", ":", "-."][ci % 4]
        for i, a in enumerate(res.arms):
            ax[0, 0].plot(a.t, a.ee_error * 1e3, ls, label=f"{label}: arm {i + 1}")
            for j in range(a.u.shape[1]):
                ax[1, i].plot(a.t, a.u[:, j], ls, color=f"C{j}", lw=1,
                              label=f"{joints_label}{j + 1} {label}" if i == 0 else None)
                if ci == 0:
                    ax[1, i].plot(a.t, a.u_hi[:, j], ":", color=f"C{j}", lw=0.7)
                    ax[1, i].plot(a.t, a.u_lo[:, j], ":", color=f"C{j}", lw=0.7)
            ax[1, i].set(title=f"arm {i + 1} torques (dotted: bounds)", xlabel="t (s)", ylabel="N m")
            ax[0, i + 1].plot(a.t, np.linalg.norm(a.u, axis=1), ls, label=label)
            ax[0, i + 1].set(title=f"arm {i + 1} input norm", xlabel="t (s)", ylabel="N m")
        if res.loads is not None and res.loads.u_ff is not None and coop:
            t = res.arms[0].t
            ax[1, narm].plot(t, res.loads.squeeze, ls, label=label)
            ax[1, narm].set(title="internal (squeeze) force", xlabel="t (s)", ylabel="N")
    ax[0, 0].set(title="end-effector error", xlabel="t (s)", ylabel="mm")
    for a in ax.ravel():
        if a.has_data() and a.get_legend_handles_labels()[0]:
            a.legend(fontsize=6)
        elif not a.has_data():
            a.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_dlcc(searches: list[dict], path: Path, title: str) -> None:
    """Each search's evaluations: smallest bound margin against payload, the DLCC marked."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, s in enumerate(searches):
        pts = sorted((h["payload"], h["margin"]) for h in s["history"] if math.isfinite(h["margin"]))
        if pts:
            x, y = zip(*pts)
            ax.plot(x, np.clip(y, -1e3, None), "o-", ms=3, color=f"C{k}", label=s["name"])
        if s["dlcc_kg"] is not None:
            ax.axvline(s["dlcc_kg"], color=f"C{k}", ls=":", lw=1)
    ax.axhline(0, color="k", lw=0.8)
    ax.set(xlabel="payload (kg)", ylabel="smallest bound margin (N m)", title=title)
    lo = min((min(h["margin"] for h in s["history"] if math.isfinite(h["margin"])) for s in searches
              if s["history"]), default=-1)
    hi = max((max(h["margin"] for h in s["history"]) for s in searches if s["history"]), default=1)
    ax.set_ylim(max(lo, -0.5 * abs(hi)) * 1.1, hi * 1.1)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
