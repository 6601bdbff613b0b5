"""Every bound function against the CLI on the same inputs: kept sets, counts, alignment
numbers and metrics identical (the CLI and the module call the same library; these tests check
that nothing is lost or changed on the way). Needs SLAMPOST_CLI (set by ctest)."""

import json
import os
import subprocess
import tempfile
import unittest

import numpy as np

import slampost

CLI = os.environ.get("SLAMPOST_CLI")


def cli(*args):
    out = subprocess.run([CLI, *map(str, args), "--json"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


@unittest.skipUnless(CLI, "SLAMPOST_CLI not set: these tests need the built slampost")
class AgainstCliTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.d = cls.tmp.name
        subprocess.run([CLI, "simulate", "--preset", "fr2-desk", "--seed", "2", "--out",
                        f"{cls.d}/sim", "-q"], check=True)
        cls.map = slampost.read_cloud(f"{cls.d}/sim/map.ply")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_simulate(self):
        s = slampost.simulate("fr2-desk", seed=2)
        np.testing.assert_array_equal(s.map.points, self.map.points)
        np.testing.assert_array_equal(s.map.attributes["is_outlier"], self.map.attributes["is_outlier"])
        with open(f"{self.d}/sim/scenario.json") as f:
            self.assertEqual(s.scenario, json.load(f))

    def test_filters(self):
        for args, kw in [(["statistical", "--k", "20", "--std", "1.0"], {"k": 20, "std": 1.0}),
                         (["radius", "--radius", "4x", "--min-neighbors", "2"], {"radius": "4x", "min_neighbors": 2})]:
            with self.subTest(args[0]):
                out = f"{self.d}/{args[0]}.ply"
                j = cli("filter", *args[:1], f"{self.d}/sim/map.ply", out, *args[1:])
                r = slampost.filter(args[0], self.map, **kw)
                self.assertEqual(len(r.kept), j["kept"])
                self.assertEqual(len(r.removed), j["removed"])
                np.testing.assert_array_equal(slampost.read_cloud(out).points, r.cloud.points)
                self.assertEqual(set(j.get("statistics", {})), set(r.statistics))
                for k, v in j.get("statistics", {}).items():
                    self.assertEqual(r.statistics[k], v, k)

    def test_upsample(self):
        out = f"{self.d}/up.ply"
        j = cli("upsample", f"{self.d}/sim/map.ply", out, "--method", "voxel-grid-dilation",
                "--search-radius", "8x", "--voxel-size", "1x", "--iterations", "2")
        r = slampost.upsample(self.map, "voxel-grid-dilation", search_radius="8x", voxel_size="1x", iterations=2)
        self.assertEqual(len(r.cloud), j["output_points"])
        np.testing.assert_array_equal(slampost.read_cloud(out).points, r.cloud.points)

    def test_align(self):
        est, gt = f"{self.d}/sim/keyframes.txt", f"{self.d}/sim/groundtruth_trajectory.txt"
        for method in ("sim3", "se3", "per-axis"):
            with self.subTest(method):
                j = cli("align", "--est", est, "--gt", gt, "--method", method)
                a = slampost.align(est=est, gt=gt, method=method).to_dict()
                for k in ("pairs", "rmse", "mean", "median", "std", "min", "max", "scale", "rotation", "translation"):
                    self.assertEqual(a[k], j[k], k)

    def test_evaluate(self):
        j = cli("eval", f"{self.d}/sim/map.ply", "--reference", f"{self.d}/sim/reference.ply",
                "--tau", "0.02", "--tau", "0.05", "--crop", "box", "--crop-margin", "0.1")
        e = slampost.evaluate(self.map, f"{self.d}/sim/reference.ply", taus=[0.02, 0.05], crop="box",
                              crop_margin=0.1).to_dict()
        for k in ("map_points", "reference_points", "accuracy_mean", "accuracy_median", "completeness_mean",
                  "deviation_pct", "chamfer", "hausdorff", "per_tau"):
            self.assertEqual(e[k], j[k], k)

    def test_write_cloud_bytes(self):
        for name, enc in [("a.pcd", "binary_compressed"), ("a.ply", "ascii")]:
            with self.subTest(name):
                flag = {"binary_compressed": "--compressed", "ascii": "--ascii"}[enc]
                subprocess.run([CLI, "convert", f"{self.d}/sim/map.ply", f"{self.d}/cli-{name}", flag, "-q"], check=True)
                slampost.write_cloud(f"{self.d}/py-{name}", self.map, encoding=enc)
                with open(f"{self.d}/cli-{name}", "rb") as a, open(f"{self.d}/py-{name}", "rb") as b:
                    self.assertEqual(a.read(), b.read())

    def test_read_trajectory(self):
        j = cli("info", f"{self.d}/sim/keyframes.txt")
        t = slampost.read_trajectory(f"{self.d}/sim/keyframes.txt")
        self.assertEqual(len(t), j["poses"])
        self.assertEqual(t.read_report["format"], j["format"])

    def test_sweep(self):
        yaml = ("datasets:\n  - {preset: fr2-desk, seed: 2}\nchain:\n  - one-of: [none, {statistical: {k: [10, 50]}}]\n"
                "evaluate: {tau: [0.02]}\n")
        path = f"{self.d}/sweep.yaml"
        with open(path, "w") as f:
            f.write(yaml)
        subprocess.run([CLI, "sweep", path, "--out", f"{self.d}/sweep", "-q"], check=True)
        r = slampost.sweep(yaml)
        with open(f"{self.d}/sweep/results.csv") as f:
            cli_rows = f.read().splitlines()
        py_rows = r.csv.splitlines()
        self.assertEqual(len(cli_rows), len(py_rows))
        # the seconds columns differ run to run; everything before them is identical
        cut = cli_rows[0].split(",").index("seconds_filter")
        for a, b in zip(cli_rows, py_rows):
            self.assertEqual(a.split(",")[:cut], b.split(",")[:cut])


class ArrayEdgeCaseTest(unittest.TestCase):
    def setUp(self):
        self.pts = np.random.default_rng(5).uniform(size=(500, 3))

    def test_float32_fortran_and_strided_arrays_give_the_same_cloud(self):
        ref = slampost.Cloud(self.pts).points
        for a in (self.pts.astype(np.float32), np.asfortranarray(self.pts),
                  np.repeat(self.pts, 2, axis=0)[::2]):
            np.testing.assert_array_equal(slampost.Cloud(a).points, ref)
            r = slampost.filter("radius", a, radius=0.1, min_neighbors=2)
            np.testing.assert_array_equal(r.kept, slampost.filter("radius", ref, radius=0.1, min_neighbors=2).kept)

    def test_empty_arrays(self):
        c = slampost.Cloud(np.zeros((0, 3)))
        self.assertEqual(len(c), 0)
        self.assertEqual(c.points.shape, (0, 3))
        self.assertEqual(len(slampost.filter("statistical", c).kept), 0)
        self.assertEqual(len(slampost.filter("radius", c, radius=1.0).kept), 0)
        with self.assertRaises(slampost.InputError):  # a relative length has no spacing to use
            slampost.filter("radius", c, radius="3x")

    def test_nan_rows_are_an_error_naming_the_row(self):
        p = self.pts.copy()
        p[7, 1] = np.nan
        with self.assertRaises(slampost.InputError) as e:
            slampost.Cloud(p)
        self.assertIn("row 7", str(e.exception))
        with self.assertRaises(slampost.InputError):
            slampost.filter("statistical", p)
        p[7, 1] = 1e39  # finite in float64, not in float32
        with self.assertRaises(slampost.InputError):
            slampost.Cloud(p)

    def test_wrong_shapes_and_types(self):
        for bad in (np.zeros((5, 2)), np.zeros(6), "not an array", np.array([["a", "b", "c"]])):
            with self.assertRaises(ValueError):
                slampost.filter("statistical", bad)
        with self.assertRaises(slampost.ParameterError):
            slampost.filter("statistical", self.pts, k="many")
        with self.assertRaises(slampost.ParameterError):
            slampost.filter("statistical", self.pts, threads=-1)


if __name__ == "__main__":
    unittest.main()
