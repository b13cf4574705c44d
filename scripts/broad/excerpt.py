#!/usr/bin/env python3
"""Writes the BROAD excerpts of tests/data/broad/ (the regression fixture CI can run):

    scripts/broad/excerpt.py BROAD/data_mat tests/data/broad

Each excerpt is 40 s of one trial at its full rate (286 Hz): 8 s of the rest before
the motion (the filter starts there), then motion. `<trial>.raw.csv` is imu-replay's
raw format (gyro to 1e-4 rad/s, accelerometer to 1e-3 m/s², field to 1e-2 µT: below
the sensor's noise, to keep the files small); `<trial>.truth.csv` holds BROAD's optical
reference (`t_s,q_w,q_x,q_y,q_z`, ENU) at every 5th sample of the motion phases,
with times identical to the raw file's.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import load_trial  # noqa: E402

# (trial, start of the excerpt, s): 8 s before its motion starts.
EXCERPTS = [
    ("07_undisturbed_fast_rotation_B", 18.5),
    ("30_disturbed_stationary_magnet_C", 22.3),
]
LENGTH_S = 40.0
TRUTH_EVERY = 5


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    data_dir, out_dir = Path(sys.argv[1]), Path(sys.argv[2])
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, start_s in EXCERPTS:
        d = load_trial(data_dir / f"{name}.mat")
        rate = d["rate_hz"]
        i0, i1 = int(round(start_s * rate)), int(round((start_s + LENGTH_S) * rate))
        times = [f"{(i - i0) / rate:.4f}" for i in range(i0, i1)]
        with open(out_dir / f"{name}.raw.csv", "w") as f:
            f.write(
                "t_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_m_s2,acc_y_m_s2,"
                "acc_z_m_s2,mag_x_uT,mag_y_uT,mag_z_uT\n"
            )
            for k, i in enumerate(range(i0, i1)):
                g, a, m = d["gyr"][i], d["acc"][i], d["mag"][i]
                f.write(
                    f"{times[k]},{g[0]:.4f},{g[1]:.4f},{g[2]:.4f},"
                    f"{a[0]:.3f},{a[1]:.3f},{a[2]:.3f},{m[0]:.2f},{m[1]:.2f},{m[2]:.2f}\n"
                )
        with open(out_dir / f"{name}.truth.csv", "w") as f:
            f.write("t_s,q_w,q_x,q_y,q_z\n")
            for k, i in enumerate(range(i0, i1)):
                q = d["opt_quat"][i]
                if k % TRUTH_EVERY or not d["movement"][i] or np.isnan(q).any():
                    continue
                q = -q if q[0] < 0 else q
                f.write(f"{times[k]},{q[0]:.6f},{q[1]:.6f},{q[2]:.6f},{q[3]:.6f}\n")
        print(f"{name}: samples {i0}..{i1} ({start_s} s + {LENGTH_S} s)")


if __name__ == "__main__":
    main()
