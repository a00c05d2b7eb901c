"""Normative bands (issue 25 item 5): Winter's shipped table against the source workbook, targets
from CSV / JSON with mean ± SD or lower / upper, units checked and converted, per-cycle errors
against the chosen target, the plot with the band."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gaitdata.errors import ConfigError
from gaitdata.gait.bands import band_errors, band_for, convert_band, load_bands
from gaitdata.lerobot import Feature, write_dataset

FPS = 100
T = 1.0
PCT = np.arange(0, 101, 2.0)


def _curve_deg(pct: np.ndarray) -> np.ndarray:
    return 30.0 + 25.0 * np.sin(2 * np.pi * pct / 100.0)


@pytest.mark.parametrize("cadence", ["slow", "natural", "fast"])
def test_shipped_winter_table_is_the_workbook(gait_data_dir: Path, cadence: str) -> None:
    book = pd.read_excel(gait_data_dir / "winter_normative_EpicToolbox_Biomechanics_Data.xlsx",
                         sheet_name=f"Joint Angles {cadence.capitalize()} Cadence")
    book = book.apply(pd.to_numeric, errors="coerce").dropna()
    assert book.shape[0] == 51
    name = "winter" if cadence == "natural" else f"winter-{cadence}"
    bands = load_bands(name)
    assert set(bands) == {"hip", "knee", "ankle"}
    for joint, b in bands.items():
        np.testing.assert_allclose(b.t_frac * 100, book["Percent Stride"])
        mean = book[f"{joint.capitalize()} Mean"].to_numpy()
        sd = book[f"{joint.capitalize()} Std. Dev."].to_numpy()
        np.testing.assert_allclose(b.mean, mean)
        assert b.lower is not None and b.upper is not None and b.unit == "deg"
        np.testing.assert_allclose(b.upper - b.mean, sd, atol=1e-9)
        np.testing.assert_allclose(b.mean - b.lower, sd, atol=1e-9)


def _dataset(tmp: Path, offset_rad: float, unit: str = "rad") -> Path:
    """A right knee that follows the target's mean (deg → rad) plus ``offset_rad``; the left knee
    is something else entirely; right heel strikes every ``T`` s."""
    n = 10
    hs = 0.25 + T * np.arange(n)
    t = np.arange(int((hs[-1] + 0.5) * FPS)) / FPS
    ph = ((t - hs[0]) % T) / T * 100.0
    right = np.deg2rad(_curve_deg(ph)) + offset_rad
    left = np.full(t.size, 2.0)
    write_dataset(
        tmp,
        [({"observation.state": np.column_stack([left, right])}, "walk",
          {"events": {"heel_strike_right": hs.tolist(),
                      "toe_off_right": (hs + 0.6 * T).tolist()}})],
        fps=FPS,
        features={"observation.state": Feature(
            "float64", (2,), ["knee_angle_left_rad", "knee_angle_right_rad"],
            {"unit": [unit, unit]})},
    )
    return tmp


def _csv_target(path: Path) -> Path:
    m = _curve_deg(PCT)
    df = pd.DataFrame({"percent": PCT, "knee_left_deg_mean": m + 40, "knee_left_deg_sd": 3.0,
                       "knee_right_deg_mean": m, "knee_right_deg_sd": 4.0})
    df.to_csv(path, index=False)
    return path


def test_csv_band_converted_and_errors_known(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    target = _csv_target(tmp_path / "t.csv")
    for offset, outside in ((0.05, 0.0), (0.1, 1.0)):  # 4 deg = 0.0698 rad: inside, outside
        ds = _dataset(tmp_path / f"ds{offset}", offset)
        status, out, err = run_gait("cycles", ds, "--target", target, "--json")
        assert status == 0, err
        doc = json.loads(out)
        info = doc["target"]["right"]
        assert info["feature"] == "observation.state.knee_angle_right_rad"
        assert info["name"] == "knee_right_deg" and info["band"] is True
        assert info["note"] == ("converted from deg to rad (the unit of "
                                "observation.state.knee_angle_right_rad)")
        rows = doc["episodes"][0]["cycles"]
        assert len(rows) == 9
        for r in rows:
            assert r["target.rms_error"] == pytest.approx(offset, abs=1e-3)
            assert r["target.mean_error"] == pytest.approx(offset, abs=1e-3)
            assert r["target.stance_rms_error"] == pytest.approx(offset, abs=1e-3)
            assert r["target.swing_rms_error"] == pytest.approx(offset, abs=1e-3)
            assert r["target.outside_band_fraction"] == outside
    status, text, _ = run_gait("cycles", ds, "--target", target, "--plot", tmp_path / "k.png")
    assert status == 0 and (tmp_path / "k.png").read_bytes()[:4] == b"\x89PNG"
    assert "target: right: observation.state.knee_angle_right_rad against knee_right_deg" in text


def test_json_band_lower_upper_and_unit_refusals(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    ds = _dataset(tmp_path / "ds", 0.0)
    m = np.deg2rad(_curve_deg(PCT))
    doc = {"percent": PCT.tolist(), "unit": "rad",
           "curves": {"knee": {"mean": m.tolist(), "lower": (m - 0.1).tolist(),
                               "upper": (m + 0.1).tolist()}}}
    (tmp_path / "t.json").write_text(json.dumps(doc))
    status, out, err = run_gait("cycles", ds, "--target", tmp_path / "t.json", "--json")
    assert status == 0, err
    res = json.loads(out)
    assert res["target"]["right"]["note"] is None  # rad against rad: as is
    assert all(r["target.outside_band_fraction"] == 0.0 and r["target.rms_error"] < 1e-3
               for r in res["episodes"][0]["cycles"])
    # a unit that is no angle: refused, naming both units
    doc["unit"] = "N"
    (tmp_path / "n.json").write_text(json.dumps(doc))
    status, out, err = run_gait("cycles", ds, "--target", tmp_path / "n.json")
    assert status == 2 and out == ""
    assert "is in N but observation.state.knee_angle_right_rad is in rad" in err
    # two curves fit the knee: refused with the names, --target-curve picks one
    doc["unit"] = "rad"
    doc["curves"]["knee_fast"] = doc["curves"]["knee"]
    (tmp_path / "two.json").write_text(json.dumps(doc))
    status, _, err = run_gait("cycles", ds, "--target", tmp_path / "two.json")
    assert status == 2 and "knee, knee_fast" in err and "--target-curve" in err
    status, _, err = run_gait("cycles", ds, "--target", tmp_path / "two.json",
                              "--target-curve", "knee_fast")
    assert status == 0, err


def test_band_errors_and_conversion_units() -> None:
    bands = load_bands("winter")
    knee = band_for(bands, "observation.state.knee_angle_r_rad")
    assert knee.name.startswith("knee")
    rad = convert_band(knee, "rad", "x")
    np.testing.assert_allclose(rad.mean, np.deg2rad(knee.mean))
    assert convert_band(rad, "deg", "x").mean == pytest.approx(knee.mean)
    with pytest.raises(ConfigError, match="no curve names its joint"):
        band_for(bands, "observation.state.load_z")
    # a curve exactly on the band's mean: zero error, inside the band
    mean, _, _ = rad.on_grid(101)
    errs = band_errors(np.vstack([mean, mean + 1.0]), rad, [0.6, np.nan])
    assert errs["rms_error"][0] == pytest.approx(0.0, abs=1e-12)
    assert errs["rms_error"][1] == pytest.approx(1.0) and errs["outside_band_fraction"][1] == 1.0
    assert np.isnan(errs["stance_rms_error"][1]) and errs["outside_band_fraction"][0] == 0.0


def test_legacy_two_column_target_still_works(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    """The CSV `--target` took before bands (cycle time, value in SI units): a mean curve."""
    ds = _dataset(tmp_path / "ds", 0.02)
    csv = tmp_path / "old.csv"
    csv.write_text("t,value\n" + "".join(f"{p / 100},{np.deg2rad(_curve_deg(np.array(p)))}\n"
                                         for p in PCT))
    status, out, err = run_gait("cycles", ds, "--target", csv, "--json")
    assert status == 0, err
    doc = json.loads(out)
    info = doc["target"]["right"]
    assert info["band"] is False and info["note"] == "the target declares no unit: taken as rad"
    for r in doc["episodes"][0]["cycles"]:
        assert r["target.rms_error"] == pytest.approx(0.02, abs=1e-3)
        assert r["target.outside_band_fraction"] is None  # no band, no fraction outside it
