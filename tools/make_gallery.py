"""Regenerate the gallery: images matching the paper's figures, made by the real pipeline.

Runs the documented ``pdeanim`` commands (exactly as a user would) into a scratch
folder and copies the figures into ``docs/gallery/``, then writes
``docs/gallery.md``. Needs ``../shared/data`` for the figures made from real meshes
(Blub, MakeHuman); those are skipped with a note when it is absent.

    python tools/make_gallery.py            # or: make gallery
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
GALLERY = ROOT / "docs" / "gallery"


def pdeanim(*args, cwd):
    cmd = [sys.executable, "-m", "pdeanim", *map(str, args)]
    print("$ pdeanim " + " ".join(map(str, args)), flush=True)
    t = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if r.returncode != 0:
        print(r.stdout[-2000:], r.stderr[-4000:], sep="\n")
        raise SystemExit(f"gallery: command failed: pdeanim {' '.join(map(str, args))}")
    print(f"  ({time.perf_counter() - t:.1f} s)")
    return r.stdout


# (figure file, caption, command args producing it, needs shared data)
def figures(work: Path):
    blub = DATA / "fish" / "blub.obj"
    base = DATA / "human" / "base.obj"
    suit = DATA / "human" / "male_elegantsuit01.obj"
    bvh = DATA / "human" / "cmu_12_03.bvh"
    return [
        ("fig01_surface_spine.png", "Fig. 1 — a PDE surface (the built-in dolphin: 5 patches and 4 blended fins) "
         "with its spine A0 (red) and boundary curves.",
         ["picture", "builtin:dolphin", "-o", "fig01_surface_spine.png"], False),
        ("fig07_spine_travelling.png", "Fig. 7 — the trout's spine over one cycle, default travelling-wave model.",
         ["swim", "--species", "trout", "-o", "trout.npz", "--plot", "fig07_spine_travelling.png"], False),
        ("fig07_spine_paper.png", "Fig. 7 — the trout's spine over one cycle with the paper's Eq. 11 and Table 1: a "
         "standing wave with fixed nodes.",
         ["swim", "--species", "trout", "--model", "paper", "-o", "trout_paper.npz",
          "--plot", "fig07_spine_paper.png"], False),
        *[(f"fig13_{s}.png", f"Figs. 13–15 — frames 1, 6, 12, 18, 24 of the {s} swimming (travelling wave).",
           ["swim", "--species", s, "-o", f"{s}.npz", "--filmstrip", f"fig13_{s}.png"], False)
          for s in ("eel", "trout", "tropical", "shark", "dolphin")],
        ("fig13_dolphin_paper.png", "The dolphin with the paper's Eq. 11 (vertical bending).",
         ["swim", "--species", "dolphin", "--model", "paper", "-o", "dolphin_paper.npz",
          "--filmstrip", "fig13_dolphin_paper.png"], False),
        ("fig12_fit_blub.png", "Fig. 12 — Keenan Crane's Blub: the mesh, the extracted cross-section curves and the "
         "PDE surface fitted to them.",
         ["fit", blub, "-o", "blub_curves.json", "--picture", "fig12_fit_blub.png"], True),
        ("fig14_blub_swim.png", "Figs. 14–15 — Blub swimming: the motion of the fitted PDE body transferred to the "
         "original mesh (frames 1, 6, 12, 18, 24).",
         ["swim", "--mesh", blub, "--species", "tropical", "-o", "blub_swim.npz",
          "--filmstrip", "fig14_blub_swim.png"], True),
        ("fig06_walk.png", "Fig. 6 — the mannequin walking (procedural walk, PDE surface regenerated every frame).",
         ["walk", "-o", "walk.npz", "--filmstrip", "fig06_walk.png"], False),
        ("fig10_run.png", "Fig. 10 — the mannequin running.",
         ["walk", "--gait", "run", "-o", "run.npz", "--filmstrip", "fig10_run.png"], False),
        ("fig06_paper_gait.png", "The paper's Eqs. 9–10 driving the feet verbatim (both feet lift together, "
         "they pass through the floor).",
         ["walk", "--gait", "paper", "-o", "paper_gait.npz", "--filmstrip", "fig06_paper_gait.png"], False),
        ("fig06_mocap.png", "A cycle taken from the CMU walk (subject 12, trial 3), in place.",
         ["walk", "--bvh", bvh, "--in-place", "-o", "mocap.npz", "--filmstrip", "fig06_mocap.png"], True),
        ("fig11_suit.png", "Fig. 11 — the walk of the MakeHuman PDE body transferred to a man in a suit.",
         ["walk", "--body", base, "--mesh", suit, "-o", "suit.npz", "--filmstrip", "fig11_suit.png"], True),
    ]


SPECIES = ("eel", "trout", "tropical", "shark", "dolphin")


def _fmt(x, digits=3):
    if x is None:
        return "–"
    if isinstance(x, str):
        return x
    if abs(x) < 1e-3 and x != 0:
        return f"{x:.1e}"
    return f"{x:.{digits}g}"


def models_page(work: Path) -> str:
    """docs/models.md: the paper's models against the defaults, measured on the files written."""
    from pdeanim.io.npz import load_animation

    lines = ["# The paper's models and the defaults, measured", "",
             "Every number below is measured by `make gallery` on the files the commands wrote "
             "(`pdeanim swim --species S [--model paper] -o S.npz`, `pdeanim walk --gait G -o G.npz`), from the "
             "vertex positions where the column says so. Paper: Eq. 11 with Table 1 as printed (swimming) and "
             "Eqs. 9–10 verbatim (gait). Defaults: the travelling wave with an inextensible midline and "
             "volume preservation, swimming in place (recoil correction is available with --recoil); the walk and "
             "run gaits (people).", "",
             "## Swimming", "",
             "| species | model | travelling index (vertices) | wave direction | tail amplitude / L | wavelength / L "
             "| Strouhal | midline length change | volume change | seam error / L |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for s in SPECIES:
        for model, name in (("travelling", f"{s}.npz"), ("paper", f"{s}_paper.npz")):
            if not (work / name).exists():
                continue
            m = load_animation(work / name).metadata.get("metrics", {})
            v = m.get("from_vertices", {})
            lines.append(f"| {s} | {model} | {_fmt(v.get('travelling_index'))} | {v.get('direction', '–')} | "
                         f"{_fmt(v.get('tail_amplitude'))} | {_fmt(v.get('wavelength'))} | {_fmt(m.get('strouhal'))} | "
                         f"{_fmt(v.get('midline_length_change'))} | {_fmt(m.get('volume_change'))} | "
                         f"{_fmt(m.get('seam_error'))} |")
    lines += ["", "## Walking and running", "",
              "| gait | stance L / R | double support | flight | foot slide per step (cm) | penetration (mm) "
              "| cadence (steps/min) | step length (m) | closure |",
              "|---|---|---|---|---|---|---|---|---|"]
    for gait, name in (("walk", "walk.npz"), ("run", "run.npz"), ("paper", "paper_gait.npz"), ("CMU mocap", "mocap.npz")):
        if not (work / name).exists():
            continue
        m = load_animation(work / name).metadata.get("metrics", {})
        v = m.get("vertices", {})
        c = m.get("closure", {})
        lines.append(f"| {gait} | {_fmt(v.get('stance_l'))} / {_fmt(v.get('stance_r'))} | {_fmt(v.get('double_support'))} | "
                     f"{_fmt(v.get('flight'))} | {_fmt(100 * v['slide_per_step_m_max'] if 'slide_per_step_m_max' in v else None)} | "
                     f"{_fmt(1000 * v['penetration_m'] if 'penetration_m' in v else None)} | "
                     f"{_fmt(v.get('cadence_steps_per_min'))} | {_fmt(v.get('step_length_m'))} | "
                     f"{_fmt(c.get('vertex_pose_m'))} |")
    lines += ["", "What the paper's models get wrong, and what the defaults do instead, is explained in the "
              "docstrings of `pdeanim.motion.swim` and `pdeanim.motion.gait`.", ""]
    return "\n".join(lines)


def main():
    GALLERY.mkdir(parents=True, exist_ok=True)
    made, skipped = [], []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name, caption, args, needs_data in figures(work):
            if needs_data and not DATA.exists():
                skipped.append((name, "../shared/data is absent"))
                continue
            try:
                pdeanim(*args, "--force", cwd=work)
            except SystemExit as exc:
                skipped.append((name, str(exc)))
                continue
            if not (work / name).exists():
                skipped.append((name, "the command wrote no figure"))
                continue
            shutil.copyfile(work / name, GALLERY / name)
            made.append((name, caption, "pdeanim " + " ".join(
                Path(a).name if isinstance(a, Path) else str(a) for a in args)))
        for s in SPECIES:  # the paper's model for every species, for the comparison page
            if not (work / f"{s}_paper.npz").exists():
                pdeanim("swim", "--species", s, "--model", "paper", "-o", f"{s}_paper.npz", "--force", cwd=work)
        (ROOT / "docs" / "models.md").write_text(models_page(work))
    lines = ["# Gallery", "",
             "Every image here is regenerated by `make gallery` (`tools/make_gallery.py`) from the real pipeline: "
             "the commands shown are run exactly as written (mesh paths point into `../shared/data`).", ""]
    for name, caption, command in made:
        lines += [f"## {caption.split(' — ')[0]}", "", caption, "", f"```sh\n{command}\n```", "",
                  f"![{caption}](gallery/{name})", ""]
    if skipped:
        lines += ["## Not regenerated this time", ""] + [f"* `{n}`: {why}" for n, why in skipped] + [""]
    (ROOT / "docs" / "gallery.md").write_text("\n".join(lines))
    print(f"gallery: {len(made)} figures in {GALLERY}, {len(skipped)} skipped")
    for n, why in skipped:
        print(f"  skipped {n}: {why}")
    return 0 if made else 1


if __name__ == "__main__":
    sys.exit(main())
