"""Write tests/data/cycles/: the project's own cycle files in every accepted form, good and bad.

Every good file holds a built-in trace (ECE15, or US06 where a longer one is needed) in another
shape, so a test can check it loads to the built-in. Every bad file is one mistake a user makes.
``BAD`` below (file → the words its CycleError must contain) is what tests/test_cycle_files.py
reads, via ``tests/data/cycles/bad_cases.json``. Re-run after changing anything here::

    .venv/bin/python scripts/make_test_cycles.py            # (re)write the folder
    .venv/bin/python scripts/make_test_cycles.py --check    # files match what this script makes
"""
from __future__ import annotations

import argparse
import codecs
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from hev_sim.cycles.library import get_cycle
from hev_sim.units import KMH_PER_MPS, MPH_PER_MPS

OUT = Path(__file__).resolve().parents[1] / "tests" / "data" / "cycles"


def _rows(t, v, fmt="{:g}", sep=",") -> str:
    return "".join(f"{fmt.format(a)}{sep}{fmt.format(b)}\n" for a, b in zip(t, v))


def _table(header: str, t, v, fmt="{:.6f}", sep=",") -> bytes:
    """UTF-8 bytes of a header line and one ``time<sep>speed`` row per sample."""
    return (header + "\n" + _rows(t, v, fmt, sep)).encode()


def _col(v, fmt="{:.6f}") -> str:
    return "".join(fmt.format(x) + "\n" for x in v)


def good_text(ece, us06) -> dict[str, bytes]:
    """name → bytes of every accepted text form (ECE15 unless the name says US06)."""
    t, v = ece.trace_time_s, ece.trace_speed_mps
    kmh, mph = v * KMH_PER_MPS, v * MPH_PER_MPS
    semi = "".join(f"{a:.0f};{b:.6f}".replace(".", ",") + "\n" for a, b in zip(t, kmh))
    utf16 = ("Time (s)\tSpeed (km/h)\n" + _rows(t, kmh, "{:.6f}", "\t")).encode("utf-16")
    ws = "% ECE-15, whitespace separated, no header\n" + "".join(
        f"  {a:8.1f}   {b:10.6f}\n" for a, b in zip(t, v))
    extra = "index,time_min,soc,speed_kph\n" + "".join(
        f"{i},{a / 60:.8f},0.6,{b:.6f}\n" for i, (a, b) in enumerate(zip(t, kmh)))
    t2 = np.arange(2 * (us06.trace_speed_mps.size - 1) + 1) * 0.5
    v2 = np.interp(t2, us06.trace_time_s, us06.trace_speed_mps)
    fastsim = "cycSecs,cycMps,cycGrade,cycRoadType\n" + "".join(
        f"{a:.0f},{b:.6f},0,0\n" for a, b in zip(t, v))
    stamps = [f"2007-04-09 08:{35 + int(a) // 60:02d}:{int(a) % 60:02d}" for a in t]
    gps = "timestamp,cycle_sec,timestep,speed_mph,accel_meters_ps\n" + "".join(
        f"{d},{a:.0f},1,{b:.6f},0.0\n" for d, a, b in zip(stamps, t, mph))
    keep = np.ones(t.size, bool)
    keep[[20, 21, 22, 90, 150]] = False                       # gaps of 2–4 s: needs resampling
    return {
        "ece15_kmh.csv": _table("time_s,speed_kmh", t, kmh),
        "ece15_km_h_slash.csv": _table("time_s,speed_km/h", t, kmh),
        "ece15_m_s_slash.csv": _table("time_s,speed_m/s", t, v),
        "ece15_paren_mph.csv": _table("Time (s),Speed (mph)", t, mph),
        "ece15_brackets.tsv": _table("time [s]\tspeed [m/s]", t, v, sep="\t"),
        "ece15_semicolon_decimal_comma.csv": ("Zeit [s];Geschwindigkeit [km/h]\n" + semi).encode(),
        "ece15_bom_crlf.csv": codecs.BOM_UTF8 + _table("time_s,v_mph", t, mph).replace(b"\n",
                                                                                      b"\r\n"),
        "ece15_utf16_excel.txt": utf16,
        "ece15_utf16_no_bom.csv": _table("time_s,speed_kmh", t, kmh).decode().encode("utf-16-le"),
        "ece15_whitespace_noheader.txt": ws.encode(),
        "ece15_speed_only_mph.csv": ("speed_mph\n" + _col(mph)).encode(),
        "ece15_speed_only_noheader.txt": _col(v).encode(),
        "ece15_time_speed_nounit.csv": _table("time,speed", t, kmh),
        "ece15_extra_columns.csv": extra.encode(),
        "ece15_fastsim_camel.csv": codecs.BOM_UTF8 + fastsim.encode(),    # FASTSim's own form
        "ece15_gps_log_dates.csv": gps.encode(),              # a date column before cycle_sec
        "ece15_comments_pipe.txt": ("# exported by a logger\n// v in mph\n").encode()
                                   + _table("t_s|speed_mph", t, mph, sep="|"),
        "ece15_gaps.csv": _table("time_s,speed_mps", t[keep], v[keep]),
        "us06_2hz.csv": _table("time_s,speed_mps", t2, v2),
        "US06.csv": _table("time_s,speed_mph", us06.trace_time_s, us06.trace_speed_mps * MPH_PER_MPS),
    }


def mat_files(ece) -> dict[str, dict[str, np.ndarray]]:
    """name → variables of the MATLAB forms: speed vectors, ADVISOR [time, speed] arrays, a named
    key, and the bad ones."""
    t, v = ece.trace_time_s, ece.trace_speed_mps
    return {
        "ece15_speed_vector.mat": {"speed_vector": v.reshape(1, -1)},
        "ece15_cyc_mph.mat": {"cyc_mph": np.column_stack([t, v * MPH_PER_MPS])},
        "ece15_cyc_mps.mat": {"cyc_mps": v.reshape(-1, 1), "time": t},
        "ece15_sch_cycle.mat": {"sch_cycle": np.column_stack([t, v])},
        "ece15_named_key.mat": {"trace_kmh": v * KMH_PER_MPS, "grade": np.zeros_like(v)},
        "bad_mat_no_speed_key.mat": {"grade": np.zeros(10), "soc": np.ones(10)},
        "bad_mat_matrix.mat": {"speed_vector": np.ones((5, 5))},
        "bad_mat_kmh_as_mps.mat": {"cyc_mps": v * KMH_PER_MPS * 3.0},
    }


def write_mat(out: Path, ece) -> None:
    """Write every :func:`mat_files` entry."""
    import scipy.io
    for name, variables in mat_files(ece).items():
        scipy.io.savemat(out / name, variables)


def write_bag(out: Path, ece) -> None:
    """An MCAP bag with the speed on cycle/speed_ref (TwistStamped), 1 Hz stamps."""
    from rosbags.typesys import Stores, get_typestore
    from hev_msgs_py.bag import BagWriter
    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    with BagWriter(out / "ece15_bag") as bag:
        bag.add_topic("/cycle/speed_ref", "geometry_msgs/msg/TwistStamped")
        for k, x in enumerate(ece.trace_speed_mps):
            msg = T["geometry_msgs/msg/TwistStamped"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                    sec=k, nanosec=0), frame_id=str(k)),
                twist=T["geometry_msgs/msg/Twist"](
                    linear=T["geometry_msgs/msg/Vector3"](x=float(x), y=0.0, z=0.0),
                    angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)))
            bag.write("/cycle/speed_ref", k * 10**9,
                      bytes(store.serialize_cdr(msg, "geometry_msgs/msg/TwistStamped")))


BAD: dict[str, tuple[bytes | None, str, dict]] = {}
"""file → (content or None if written elsewhere, words the error must contain, load options)."""


MPS = "time_s,speed_mps\n"
"""The header of most bad files (time in s, speed in m/s)."""


def _bad(name, content, match, **opts):
    BAD[name] = (content.encode() if isinstance(content, str) else content, match, opts)


def bad_files(ftp, ece, us06) -> None:
    """One file per mistake."""
    ftp_kmh = _rows(ftp.trace_time_s, ftp.trace_speed_mps * KMH_PER_MPS, "{:.4f}")
    us06_mps = _rows(us06.trace_time_s, us06.trace_speed_mps, "{:.4f}")
    ece_mph = _rows(ece.trace_time_s, ece.trace_speed_mps * MPH_PER_MPS, "{:.4f}")
    ece_mps = _rows(ece.trace_time_s, ece.trace_speed_mps, "{:.4f}")
    ece_kmh = _rows(ece.trace_time_s, ece.trace_speed_mps * KMH_PER_MPS, "{:.4f}")
    _bad("bad_ftp75_kmh_as_mps.csv", MPS + ftp_kmh, "looks like km/h")
    _bad("bad_ece15_mps_as_kmh.csv", "time_s,speed_kmh\n" + ece_mps, "looks like m/s declared as km/h")
    _bad("bad_us06_mps_as_kmh.csv", "time_s,speed_kmh\n" + us06_mps,
         "declared as km/h: pass speed_unit='m/s'")        # |a| ≥ 0.5 m/s², caught by a·v
    _bad("bad_ece15_mph_as_kmh.csv", "time_s,speed_kmh\n" + ece_mph, "or mph declared as km/h")
    _bad("bad_constant_1e9.csv", MPS + "0,1e9\n1,1e9\n2,1e9\n", "top speed")
    _bad("bad_nan.csv", MPS + "0,0\n1,nan\n2,0\n", "nan at sample 1")
    _bad("bad_inf.csv", MPS + "0,0\n1,inf\n2,0\n", "inf at sample 1")
    _bad("bad_negative.csv", MPS + "0,0\n1,-0.5\n2,0\n", "negative speed")
    _bad("bad_backwards.csv", MPS + "0,0\n2,1\n1,0\n", "time goes backwards")
    _bad("bad_duplicate_time.csv", MPS + "0,0\n1,1\n1,2\n2,0\n", "duplicated time")
    _bad("bad_non_uniform.csv", MPS + "0,0\n1,1\n3,1\n4,0\n", "resample='linear'")
    _bad("bad_hour_gap.csv", MPS + "0,0\n1,1\n3601,1\n3602,0\n", "gap of 3600 s",
         resample="linear")
    _bad("bad_huge_duration.csv", "0,0\n1e8,0\n", "max_duration_s", speed_unit="m/s")
    _bad("bad_no_unit.csv", "time,speed\n" + ece_kmh, "speed unit is not declared")
    _bad("bad_unknown_unit.csv", "time_s,speed_furlongs\n0,0\n1,1\n", "speed unit is not declared")
    _bad("bad_text_cell.csv", MPS + "0,0\n1,abc\n2,0\n", "'abc' is not a number")
    _bad("bad_one_row.csv", MPS + "0,0\n", "≥ 2 data rows")
    _bad("bad_header_only.csv", MPS, "≥ 2 data rows")
    _bad("bad_empty.csv", "", "no data rows")
    _bad("bad_only_comments.csv", "# nothing\n# here\n", "no data rows")
    _bad("bad_short_row.csv", "time_s,speed_mps,soc\n0,0,1\n1\n2,0,1\n", "column 2 is missing")
    _bad("bad_nul_filled.csv", b"\x00" * 512, "binary")
    _bad("bad_binary.csv", bytes(range(256)) * 4, "binary")
    _bad("bad_latin1.csv", "time_s,Geschwindigkeit (km/h) \xb0\n0,0\n1,1\n".encode("latin-1"),
         "not UTF-8")
    _bad("bad_html.csv", "<!DOCTYPE html>\n<html lang=\"en\">\n<head><title>cycles/us06.csv at "
         "main</title></head>\n</html>\n", "is an HTML page")
    _bad("bad_thousands_separator.csv", "time_s,speed_kmh\n998,0\n999,0\n1,000,0\n",
         "3 fields but the header has 2")
    _bad("bad_xlsx.xlsx", b"PK\x03\x04" + b"\x14\x00" * 40, "spreadsheet")
    _bad("bad_harsh_braking.csv", "time_s,speed_kmh\n0,100\n1,50\n2,0\n", "friction limit")
    _bad("bad_10hz_unasked.csv", MPS + _rows(np.arange(31) * 0.1, np.linspace(0, 3, 31), "{:.3f}"),
         "sampled every 0.1 s", dt_s=1.0)
    _bad("bad_speed_only_no_dt.csv", "speed_mph\n0\n1\n2\n1\n0\n", "sample_dt_s")
    _bad("bad_mat_no_speed_key.mat", None, "no speed variable")
    _bad("bad_mat_matrix.mat", None, "shape (5, 5)")
    _bad("bad_mat_kmh_as_mps.mat", None, "implausible", sample_dt_s=1.0)
    v73 = (b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Thu Dec 17 2026 HDF5 schema "
           b"1.00 .").ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02IM" + b"\x89HDF\r\n\x1a\n"
    _bad("bad_mat_v73_hdf5.mat", v73 + b"\x00" * 64, "MATLAB v7.3 (HDF5) files are not read")
    _bad("bad_mat_not_mat.mat", MPS + "0,0\n1,1\n", "not a readable MATLAB")
    _bad("bad_bag_wrong_topic", None, "topic 'vehicle/speed' has 0 samples", topic="vehicle/speed")


def build(out: Path) -> None:
    """Write every file into ``out`` (a fresh folder)."""
    ece, us06, ftp = get_cycle("ECE15"), get_cycle("US06"), get_cycle("FTP75")
    out.mkdir(parents=True, exist_ok=True)
    for name, data in good_text(ece, us06).items():
        (out / name).write_bytes(data)
    write_mat(out, ece)
    write_bag(out, ece)
    bad_files(ftp, ece, us06)
    shutil.copytree(out / "ece15_bag", out / "bad_bag_wrong_topic")
    for name, (data, _, _) in BAD.items():
        if data is not None:
            (out / name).write_bytes(data)
    cases = {name: {"match": m, "options": o} for name, (_, m, o) in BAD.items()}
    (out / "bad_cases.json").write_text(json.dumps(cases, indent=1, ensure_ascii=False) + "\n")


def _listing(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and not p.name.endswith((".mcap", ".mat", "metadata.yaml"))}


def main(argv=None) -> int:
    """Write (or ``--check``) tests/data/cycles/."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="compare instead of writing")
    args = ap.parse_args(argv)
    if not args.check:
        if OUT.exists():
            shutil.rmtree(OUT)
        build(OUT)
        print(f"wrote {len(list(OUT.rglob('*')))} entries under {OUT}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        build(Path(tmp) / "cycles")
        want, have = _listing(Path(tmp) / "cycles"), _listing(OUT)
    diff = sorted(k for k in set(want) | set(have) if want.get(k) != have.get(k))
    print("ok" if not diff else f"differ: {diff}")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
