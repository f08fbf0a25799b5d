"""Post-processing of mpsflow runs: one reader of a run's output and the shared metrics.

    io       the run folder: case.toml (resolved case), stats.csv, summary.toml, snapshots
    metrics  figures shared by several scripts (dam-break front, speeds at rest, reference
             values, droplet radius and pressure jump, medians of summaries)
    plots    matplotlib without a display, and saving a figure

io and metrics need only the standard library (stats.csv, summary.toml and case.toml); the
snapshot readers and plots need numpy, h5py and matplotlib (scripts/setup --plots makes
scripts/.venv with them).

The scripts under scripts/<group>/ import the package after the line

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post

so that they run from anywhere, as `python3 scripts/<group>/<name>.py ...` from the repo root.
"""
