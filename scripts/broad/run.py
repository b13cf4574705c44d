#!/usr/bin/env python3
"""The BROAD benchmark (Laidig, Caruso, Cereatti, Seel, Data 6(7), 2021) over
`vinebench imu-replay` and VQF, with BROAD's own metric.

    scripts/broad/run.py BROAD/data_mat --vinebench target/debug/vinebench --out broad-out

For every trial of BROAD's trials.json that is in the data folder (.mat or .hdf5), it
writes the trial as imu-replay's raw CSV (BROAD's IMU data is already in imu-replay's
units: gyro rad/s, accelerometer m/s², magnetometer µT, one body frame), runs each
filter over it with one parameter set for all trials, and scores the estimate against
BROAD's optical reference with BROAD's metric (example_code/broad_utils.py): the error
quaternion q_imu ⊗ q_opt⁻¹ in the earth frame, its total angle, its heading part (about
earth z) and its inclination part, RMS over the samples of the motion phases, no
alignment. BROAD's reference is in the IMU's ENU earth frame, which is imu-replay's
output frame (x east, y north, z up) and VQF's.

Filters: `--filter LABEL=COMMAND` (repeatable), COMMAND a command line that gets the raw
file in place of a `{}` word (or appended) and prints imu-replay's orientation CSV. Without --filter: the on-board
filter (`vinebench`: BIN imu-replay) and the textbook Mahony filter (`plain`: BIN
imu-replay --plain). VQF (the `vqf` package, `VQF(Ts).updateBatch`, its defaults) runs
unless --no-vqf.

Prints a table per group (all, undisturbed, disturbed, rotation, translation, combined,
magnetic = stationary + attached magnet, tapping, vibration) and per trial: total RMSE,
with heading / inclination in results.json; writes results.json, trials.csv and
broad.png (groups and trials) into --out.
"""

import argparse
import json
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np

# The groups the table shows: BROAD's, plus `magnetic` (both magnet groups).
GROUPS = [
    ("all", ["all_trials"]),
    ("undisturbed", ["undisturbed"]),
    ("disturbed", ["disturbed"]),
    ("rotation", ["rotation"]),
    ("translation", ["translation"]),
    ("combined", ["combined"]),
    ("magnetic", ["stationary_magnet", "attached_magnet"]),
    ("tapping", ["tapping"]),
    ("vibration", ["vibration"]),
]
METRICS = ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")


def quat_mult(q1, q2):
    """Hamilton product, row-wise, (w, x, y, z)."""
    w1, x1, y1, z1 = q1.T
    w2, x2, y2, z2 = q2.T
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=1,
    )


def broad_rmse(imu_quat, opt_quat, movement):
    """BROAD's calculateRMSE (broad_utils.py, MIT): total / heading / inclination RMSE,
    degrees, over the motion phases; NaN reference samples are left out."""
    imu_quat = imu_quat / np.linalg.norm(imu_quat, axis=1)[:, None]
    opt_quat = opt_quat / np.linalg.norm(opt_quat, axis=1)[:, None]
    inv = opt_quat * np.array([1.0, -1.0, -1.0, -1.0])
    d = quat_mult(imu_quat, inv)
    d = d / np.linalg.norm(d, axis=1)[:, None]
    total = 2 * np.arccos(np.clip(np.abs(d[:, 0]), 0, 1))
    heading = 2 * np.arctan(np.abs(d[:, 3] / d[:, 0]))
    incl = 2 * np.arccos(np.clip(np.sqrt(d[:, 0] ** 2 + d[:, 3] ** 2), 0, 1))

    def rms(e):
        return float(np.rad2deg(np.sqrt(np.nanmean(e[movement] ** 2))))

    return dict(
        total_rmse_deg=rms(total),
        heading_rmse_deg=rms(heading),
        inclination_rmse_deg=rms(incl),
    )


def load_trial(path):
    """gyr, acc, mag, opt_quat, movement, rate of one BROAD file (.mat or .hdf5)."""
    if path.suffix == ".mat":
        import scipy.io as spio

        d = spio.loadmat(path)
        get = lambda k: np.asarray(d[k])  # noqa: E731
    else:
        import h5py

        f = h5py.File(path, "r")
        get = lambda k: np.asarray(f[k])  # noqa: E731
    rate = float(np.asarray(get("sampling_rate")).squeeze())
    return dict(
        gyr=np.ascontiguousarray(get("imu_gyr"), dtype=float),
        acc=np.ascontiguousarray(get("imu_acc"), dtype=float),
        mag=np.ascontiguousarray(get("imu_mag"), dtype=float),
        opt_quat=np.asarray(get("opt_quat"), dtype=float),
        movement=np.asarray(get("movement")).squeeze().astype(bool),
        rate_hz=rate,
    )


def write_raw_csv(path, data, start=0, stop=None):
    """imu-replay's raw CSV of samples [start, stop), time from the first, s."""
    stop = len(data["gyr"]) if stop is None else stop
    n = stop - start
    t_s = np.arange(n) / data["rate_hz"]
    rows = np.column_stack(
        [t_s, data["gyr"][start:stop], data["acc"][start:stop], data["mag"][start:stop]]
    )
    header = (
        "t_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_m_s2,acc_y_m_s2,acc_z_m_s2,"
        "mag_x_uT,mag_y_uT,mag_z_uT"
    )
    np.savetxt(path, rows, delimiter=",", header=header, comments="", fmt="%.9g")


def run_command(command, raw_path):
    """Quaternions (w, x, y, z) that a command prints for a raw file."""
    words = shlex.split(command)
    # `{}` marks where the raw file goes; else it is the last argument.
    if "{}" in words:
        words = [str(raw_path) if w == "{}" else w for w in words]
    else:
        words.append(str(raw_path))
    out = subprocess.run(words, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{command} {raw_path}: exit {out.returncode}: {out.stderr.strip()}")
    lines = out.stdout.splitlines()
    return np.loadtxt(lines[1:], delimiter=",", ndmin=2)[:, 1:5]


def run_vqf(data):
    """VQF 2.1.2 with its defaults, 9D quaternion (ENU)."""
    from vqf import VQF

    v = VQF(1.0 / data["rate_hz"])
    return v.updateBatch(data["gyr"], data["acc"], data["mag"])["quat9D"]


def group_means(results, trials, labels):
    """{group: {label: {metric: mean over the group's trials}}}, and trial counts."""
    out, counts = {}, {}
    for name, members in GROUPS:
        in_group = [
            t for t in results if set(members) & set(trials[t]["groups"])
        ]
        counts[name] = len(in_group)
        out[name] = {
            label: {
                m: float(np.mean([results[t][label][m] for t in in_group]))
                if in_group
                else float("nan")
                for m in METRICS
            }
            for label in labels
        }
    return out, counts


def print_tables(results, groups, counts, labels):
    """Markdown tables: groups, then trials (total RMSE, degrees)."""
    print("| group (trials) | " + " | ".join(labels) + " |")
    print("|---|" + "---|" * len(labels))
    for name, _ in GROUPS:
        cells = [f"{groups[name][l]['total_rmse_deg']:.2f}" for l in labels]
        print(f"| {name} ({counts[name]}) | " + " | ".join(cells) + " |")
    print()
    print("| trial | " + " | ".join(labels) + " |")
    print("|---|" + "---|" * len(labels))
    for t in results:
        cells = [f"{results[t][l]['total_rmse_deg']:.2f}" for l in labels]
        print(f"| {t} | " + " | ".join(cells) + " |")


def plot(path, results, groups, counts, labels):
    """Bars of total RMSE per group (top) and per trial (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(13, 8.5))
    width = 0.8 / len(labels)
    names = [n for n, _ in GROUPS]
    for i, label in enumerate(labels):
        x = np.arange(len(names)) + (i - (len(labels) - 1) / 2) * width
        top.bar(x, [groups[n][label]["total_rmse_deg"] for n in names], width, label=label)
        trials = list(results)
        x = np.arange(len(trials)) + (i - (len(labels) - 1) / 2) * width
        bottom.bar(x, [results[t][label]["total_rmse_deg"] for t in trials], width, label=label)
    top.set_xticks(np.arange(len(names)), [f"{n}\n({counts[n]})" for n in names])
    top.set_ylabel("mean total RMSE, °")
    top.set_title("BROAD: total orientation RMSE over the motion phases, one parameter set")
    top.legend()
    top.grid(axis="y", alpha=0.3)
    trials = list(results)
    bottom.set_xticks(np.arange(len(trials)), [t[:2] for t in trials])
    bottom.set_xlabel("trial (BROAD number)")
    bottom.set_ylabel("total RMSE, °")
    bottom.set_yscale("log")
    bottom.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def parse_filters(args):
    if not args.filter:
        return [
            ("vinebench", f"{args.vinebench} imu-replay"),
            ("plain", f"{args.vinebench} imu-replay --plain"),
        ]
    out = []
    for spec in args.filter:
        label, sep, command = spec.partition("=")
        if not sep or not label or not command:
            sys.exit(f"--filter {spec!r}: expected LABEL=COMMAND")
        out.append((label, command))
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("data", type=Path, help="BROAD's data_mat or data_hdf5 folder")
    p.add_argument("--vinebench", default="target/debug/vinebench", help="the binary")
    p.add_argument("--filter", action="append", metavar="LABEL=COMMAND")
    p.add_argument("--no-vqf", action="store_true")
    p.add_argument("--out", type=Path, default=Path("broad-out"))
    p.add_argument("--only", help="run the trials whose name contains this")
    args = p.parse_args()

    trials_json = args.data / "trials.json"
    if not trials_json.is_file():
        sys.exit(f"{trials_json}: not found (give BROAD's data_mat or data_hdf5 folder)")
    trials = json.loads(trials_json.read_text())["trials"]
    filters = parse_filters(args)
    labels = [l for l, _ in filters] + ([] if args.no_vqf else ["VQF"])
    args.out.mkdir(parents=True, exist_ok=True)
    raw_dir = args.out / "raw"
    raw_dir.mkdir(exist_ok=True)

    results = {}
    for name in sorted(trials):
        if args.only and args.only not in name:
            continue
        files = [args.data / f"{name}{ext}" for ext in (".mat", ".hdf5")]
        found = [f for f in files if f.is_file()]
        if not found:
            continue  # not in this copy of BROAD
        data = load_trial(found[0])
        raw = raw_dir / f"{name}.csv"
        if not raw.is_file():
            write_raw_csv(raw, data)
        results[name] = {}
        for label, command in filters:
            q = run_command(command, raw)
            results[name][label] = broad_rmse(q, data["opt_quat"], data["movement"])
        if not args.no_vqf:
            results[name]["VQF"] = broad_rmse(
                run_vqf(data), data["opt_quat"], data["movement"]
            )
        cells = "  ".join(f"{l} {results[name][l]['total_rmse_deg']:6.2f}" for l in labels)
        print(f"{name}: {cells}", file=sys.stderr)
    if not results:
        sys.exit(f"{args.data}: no trial of trials.json found")

    groups, counts = group_means(results, trials, labels)
    print_tables(results, groups, counts, labels)
    (args.out / "results.json").write_text(
        json.dumps(dict(groups=groups, counts=counts, trials=results), indent=1)
    )
    with open(args.out / "trials.csv", "w") as f:
        f.write("trial,filter," + ",".join(METRICS) + "\n")
        for t, per in results.items():
            for l in labels:
                f.write(f"{t},{l}," + ",".join(f"{per[l][m]:.4f}" for m in METRICS) + "\n")
    plot(args.out / "broad.png", results, groups, counts, labels)
    print(f"\nwrote {args.out}/results.json, trials.csv, broad.png", file=sys.stderr)


if __name__ == "__main__":
    main()
