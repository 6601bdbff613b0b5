"""Tests of the Python module against oracles: numpy brute force, analytic transforms, the exact
APE values of the shared EuRoC files (docs/PYTHON.md restates them), and the CLI on the same data.
Run by ctest (python.pytest) with PYTHONPATH set to the build's python folder."""

import gc
import hashlib
import json
import os
import subprocess
import tempfile
import threading
import time
import unittest

import numpy as np

import slampost


def data_dir():
    d = os.environ.get("SLAMPOST_DATA")
    if d:
        return d
    src = os.environ.get("SLAMPOST_SOURCE", os.path.join(os.path.dirname(__file__), "..", ".."))
    return os.path.join(src, "..", "shared", "data")


def random_cloud(n=3000, seed=1):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, size=(n, 3))
    pts[: n // 20] *= 4  # a sparse outer shell: points the filters remove
    return pts


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


class CloudTest(unittest.TestCase):
    def test_views_share_the_cloud_memory(self):
        c = slampost.Cloud(random_cloud(100), attributes={"id": np.arange(100, dtype=np.int32)})
        self.assertEqual(len(c), 100)
        self.assertEqual(c.points.dtype, np.float32)
        self.assertEqual(c.points.shape, (100, 3))
        self.assertTrue(np.shares_memory(c.points, c.points))
        c.points[0] = (7, 8, 9)  # a view: writes reach the cloud
        self.assertEqual(tuple(c.points[0]), (7.0, 8.0, 9.0))
        self.assertEqual(c.attribute_type("id"), "int32")
        self.assertEqual(c.attributes["id"][42], 42)
        self.assertIsNone(c.colors)

    def test_a_view_keeps_its_owner_alive(self):
        p = slampost.Cloud(np.arange(30.0).reshape(10, 3)).points
        gc.collect()
        self.assertEqual(float(p.sum()), float(np.arange(30.0).sum()))
        r = slampost.upsample(random_cloud(500), "voxel-grid-dilation", iterations=1)
        q = r.cloud.points
        n = len(r.cloud)
        del r
        gc.collect()
        self.assertEqual(q.shape, (n, 3))
        self.assertTrue(np.isfinite(q).all())
        k = slampost.filter("radius", random_cloud(200), radius=0.3, min_neighbors=1).kept
        gc.collect()
        self.assertTrue((np.diff(k.astype(np.int64)) > 0).all())
        self.assertFalse(k.flags.writeable)  # result arrays are read-only

    def test_attribute_names_are_checked(self):
        p = random_cloud(5)
        for bad in ({"x": np.zeros(5)}, {"red": np.zeros(5)}, {"has space": np.zeros(5)}, {1: np.zeros(5)}):
            with self.assertRaises(slampost.ParameterError):
                slampost.Cloud(p, attributes=bad)
        with self.assertRaises(slampost.ParameterError):
            slampost.Cloud(p, attributes=[("a", np.zeros(5))])

    def test_write_and_read_back_every_attribute(self):
        pts = random_cloud(50)
        colors = np.tile(np.array([[10, 20, 30]], np.uint8), (50, 1))
        c = slampost.Cloud(pts, colors=colors, attributes={"label": np.arange(50, dtype=np.uint8)})
        with tempfile.TemporaryDirectory() as d:
            for name in ("a.ply", "a.pcd"):
                path = os.path.join(d, name)
                slampost.write_cloud(path, c)
                back = slampost.read_cloud(path)
                np.testing.assert_array_equal(back.points, c.points)
                np.testing.assert_array_equal(back.colors, colors)
                np.testing.assert_array_equal(back.attributes["label"], np.arange(50))
                self.assertEqual(back.read_report["points_in_file"], 50)

    def test_threads_do_not_change_the_bytes_or_the_cloud(self):
        c = slampost.Cloud(random_cloud(150_000), attributes={"label": np.arange(150_000) % 7})
        with tempfile.TemporaryDirectory() as d:
            for name, encoding in (("a.ply", "binary"), ("a.pcd", "binary_compressed"), ("b.ply", "ascii")):
                one, two = os.path.join(d, "1" + name), os.path.join(d, "2" + name)
                slampost.write_cloud(one, c, encoding=encoding, threads=1)
                slampost.write_cloud(two, c, encoding=encoding, threads=2)
                with open(one, "rb") as f1, open(two, "rb") as f2:
                    self.assertEqual(f1.read(), f2.read(), name)
                a, b = slampost.read_cloud(one, threads=1), slampost.read_cloud(one, threads=2)
                np.testing.assert_array_equal(a.points, b.points)
                np.testing.assert_array_equal(a.points, c.points)
                np.testing.assert_array_equal(a.attributes["label"], b.attributes["label"])
        with self.assertRaises(slampost.ParameterError):
            slampost.read_cloud(one, threads=-1)

    def test_non_finite_points_are_dropped_and_counted(self):
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "m.txt")
            with open(path, "w") as f:
                f.write("0 0 0\nnan 1 1\n1 1 1\n")
            c = slampost.read_cloud(path)
            self.assertEqual(len(c), 2)
            self.assertEqual(c.read_report["dropped_non_finite"], 1)

    def test_a_bad_file_raises_input_error_with_its_place(self):
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "bad.ply")
            with open(path, "w") as f:
                f.write("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
                        "property float y\nproperty float z\nend_header\n0 0 0\n1 1\n")
            with self.assertRaises(slampost.InputError) as e:
                slampost.read_cloud(path)
            self.assertIn("bad.ply", str(e.exception))
            self.assertIn(":9", str(e.exception))  # the line of the short record
            self.assertIsInstance(e.exception, ValueError)

    def test_arrays_of_the_wrong_shape_are_refused(self):
        with self.assertRaises(slampost.ParameterError):
            slampost.Cloud(np.zeros((4, 2)))
        with self.assertRaises(slampost.ParameterError):
            slampost.Cloud(np.zeros((4, 3)), colors=np.full((4, 3), 300))

    def test_select_keeps_attributes(self):
        c = slampost.Cloud(random_cloud(10), attributes={"id": np.arange(10, dtype=np.int32)})
        s = c.select([3, 1])
        np.testing.assert_array_equal(s.attributes["id"], [3, 1])
        with self.assertRaises(slampost.ParameterError):
            c.select([10])
        mask = np.zeros(10, bool)
        mask[[2, 5]] = True
        np.testing.assert_array_equal(c.select(mask).attributes["id"], [2, 5])
        for bad in ([0.7, 1.9], np.zeros((2, 2), int), mask[:4]):
            with self.assertRaises(slampost.ParameterError):
                c.select(bad)


class ModelTest(unittest.TestCase):
    """The real COLMAP model of tests/data (its figures from `colmap model_analyzer`)."""

    def model_dir(self):
        src = os.environ.get("SLAMPOST_SOURCE", os.path.join(os.path.dirname(__file__), "..", ".."))
        return os.path.join(src, "tests", "data", "colmap_cyprus")

    def test_read_model_gives_points_lists_and_keyframes(self):
        m = slampost.read_model(self.model_dir())
        self.assertEqual(m["format"], "colmap binary")
        pts, kf = m["points"], m["keyframes"]
        self.assertEqual(len(pts), 1180)
        self.assertEqual(len(kf), 9)
        self.assertEqual(m["cameras"][0]["model"], "SIMPLE_RADIAL")
        offsets, values = pts.lists["keyframes"]
        self.assertEqual(offsets.shape, (1181,))
        self.assertEqual(int(offsets[-1]), 4800)  # 4,811 observations, 11 repeated keyframes
        self.assertTrue(np.all(values < 9))
        counts = np.diff(offsets.astype(np.int64))
        np.testing.assert_array_equal(counts, pts.attributes["observations"])
        # first_keyframe is the first listed keyframe of each point (COLMAP)
        np.testing.assert_array_equal(values[offsets[:-1]], pts.attributes["first_keyframe"])

    def test_read_cloud_takes_a_model_and_keeps_the_lists_through_a_ply(self):
        c = slampost.read_cloud(self.model_dir())
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "m.ply")
            slampost.write_cloud(path, c)
            back = slampost.read_cloud(path)
        for a, b in zip(c.lists["keyframes"], back.lists["keyframes"]):
            np.testing.assert_array_equal(a, b)


class TrajectoryTest(unittest.TestCase):
    def test_tum_round_trip(self):
        n = 20
        rng = np.random.default_rng(4)
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        q[q[:, 3] < 0] *= -1
        tum = np.c_[np.arange(n) * 0.5, rng.uniform(-1, 1, size=(n, 3)), q]
        t = slampost.Trajectory.from_tum(tum)
        self.assertEqual(len(t), n)
        np.testing.assert_allclose(t.to_tum(), tum)
        np.testing.assert_allclose(t.orientations, q)  # x y z w, as TUM
        t2 = slampost.Trajectory(tum[:, 1:4], orientations=q, stamps=tum[:, 0])
        np.testing.assert_allclose(t2.to_tum(), tum)
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "t.txt")
            slampost.write_trajectory(path, t)
            np.testing.assert_allclose(slampost.read_trajectory(path).to_tum(), tum, atol=1e-6)

    def test_bad_rows_are_refused(self):
        tum = np.zeros((3, 8))
        tum[:, 7] = 1.0
        tum[:, 0] = [0, 1, 2]
        bad = tum.copy()
        bad[1, 2] = np.nan
        with self.assertRaises(slampost.InputError) as e:
            slampost.Trajectory.from_tum(bad)
        self.assertIn("row 1", str(e.exception))
        bad = tum.copy()
        bad[2, 4:8] = 0
        with self.assertRaises(slampost.InputError) as e:
            slampost.Trajectory.from_tum(bad)
        self.assertIn("zero quaternion", str(e.exception))
        with self.assertRaises(slampost.ParameterError):
            slampost.Trajectory(np.zeros((3, 2)))


class FilterTest(unittest.TestCase):
    def test_radius_filter_equals_brute_force(self):
        pts = random_cloud().astype(np.float32).astype(np.float64)
        r = slampost.filter("radius", pts, radius=0.15, min_neighbors=3)
        d2 = ((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1)
        counts = (d2 <= 0.15 ** 2).sum(1) - 1  # the point is not its own neighbour
        near = np.abs(np.sqrt(d2) - 0.15) < 1e-6  # float32 ties at the radius, none expected
        self.assertFalse(near[~np.eye(len(pts), dtype=bool)].any())
        np.testing.assert_array_equal(r.kept, np.flatnonzero(counts >= 3))
        np.testing.assert_array_equal(r.removed, np.flatnonzero(counts < 3))
        self.assertEqual(len(r.cloud), len(r.kept))

    def test_statistical_filter_equals_brute_force(self):
        pts = random_cloud().astype(np.float32).astype(np.float64)
        k, h = 10, 1.0
        r = slampost.filter("statistical", pts, k=k, std=h)
        d = np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1))
        np.fill_diagonal(d, np.inf)
        mean_k = np.sort(d, axis=1)[:, :k].mean(1)
        threshold = mean_k.mean() + h * mean_k.std(ddof=1)  # PCL: sample standard deviation
        self.assertAlmostEqual(r.parameters["threshold"], threshold, delta=1e-6 * threshold)
        margin = np.abs(mean_k - threshold) > 1e-6 * threshold
        kept = np.zeros(len(pts), bool)
        kept[r.kept] = True
        np.testing.assert_array_equal(kept[margin], (mean_k <= threshold)[margin])

    def test_same_result_for_any_thread_count(self):
        pts = random_cloud(4000)
        a = slampost.upsample(pts, "voxel-grid-dilation", threads=1, iterations=1)
        b = slampost.upsample(pts, "voxel-grid-dilation", threads=2, iterations=1)
        np.testing.assert_array_equal(a.cloud.points, b.cloud.points)
        c = slampost.filter("statistical", pts, threads=1, k=8)
        e = slampost.filter("statistical", pts, threads=2, k=8)
        np.testing.assert_array_equal(c.kept, e.kept)

    def test_parameters_are_checked_with_the_registry_messages(self):
        with self.assertRaises(slampost.ParameterError) as e:
            slampost.filter("statistical", random_cloud(100), k=0)
        self.assertIn("statistical.k", str(e.exception))
        with self.assertRaises(slampost.ParameterError) as e:
            slampost.filter("statistical", random_cloud(100), kk=3)
        self.assertIn("unknown parameter 'kk'", str(e.exception))
        with self.assertRaises(slampost.ParameterError):
            slampost.filter("voxel-grid-dilation", random_cloud(100))
        with self.assertRaises(ValueError):
            slampost.filter("no-such-stage", random_cloud(100))

    def test_an_upsamplers_report_counts_its_output(self):
        r = slampost.upsample(random_cloud(800), "voxel-grid-dilation", iterations=1, margin=0.5)
        d = r.to_dict()
        self.assertEqual(d["output_points"], len(r.cloud))
        self.assertEqual(d["mls"]["output_points"], len(r.cloud))
        self.assertEqual(len(r.source), len(r.cloud))

    def test_an_upsamplers_density_target(self):
        # A dense plane (1 mm grid): with a 5 mm target and keep_input it gains under 2 % (no
        # added point within 5 mm of an input point); with the target off, many times its size.
        g = np.arange(0.0, 0.2, 0.001)
        u, v = [a.ravel() for a in np.meshgrid(g, g)]
        dense = slampost.Cloud(np.column_stack([u, v, 0.01 * np.sin(u)]))
        kw = dict(search_radius="4x", upsampling_radius="1.5x", step="0.5x", keep_input=True)
        on = slampost.upsample(dense, "sample-local-plane", target_spacing="0.005", **kw)
        off = slampost.upsample(dense, "sample-local-plane", target_spacing="off", **kw)
        self.assertLess(len(on.cloud) - len(dense), 0.02 * len(dense))
        self.assertGreater(len(off.cloud), 5 * len(dense))
        self.assertEqual(on.to_dict()["parameters"]["target_spacing"], 0.005)
        with self.assertRaises(slampost.ParameterError):
            slampost.upsample(dense, "sample-local-plane", target_spacing="0")

    def test_the_mesh_stage_returns_its_surface_and_its_samples(self):
        # Points on the six faces of the unit cube, seen from its centre (the nearest keyframe).
        g = np.linspace(0.0, 1.0, 15)
        u, v = [a.ravel() for a in np.meshgrid(g, g)]
        faces = []
        for axis in range(3):
            for side in (0.0, 1.0):
                f = np.empty((len(u), 3))
                f[:, axis], f[:, (axis + 1) % 3], f[:, (axis + 2) % 3] = side, u, v
                faces.append(f)
        pts = np.unique(np.round(np.vstack(faces), 9), axis=0)
        pts += np.random.default_rng(3).normal(0, 0.002, pts.shape)
        kf = np.array([[0, 0.5, 0.5, 0.5, 0, 0, 0, 1]], float)
        r = slampost.upsample(pts, "mesh", keyframes=kf, threads=1)
        self.assertEqual(r.name, "upsample:mesh")
        self.assertEqual(r.mesh_faces.shape[1], 3)
        self.assertGreater(len(r.mesh_faces), 1000)
        self.assertEqual(r.mesh_faces.dtype, np.uint32)
        self.assertLess(int(r.mesh_faces.max()), len(r.mesh_vertices))
        self.assertEqual(r.statistics["mesh_faces"], len(r.mesh_faces))
        # every sample lies on the cube's surface (within two spacings: corners are cut)
        p = np.asarray(r.cloud.points, float)
        dist = np.minimum(np.abs(p), np.abs(p - 1)).min(axis=1)
        self.assertLess(float(dist.max()), 2 * (1 / 14))
        self.assertIsNone(slampost.upsample(pts, "mls-smoothing").mesh_faces)
        two = slampost.upsample(pts, "mesh", keyframes=kf, threads=2)
        np.testing.assert_array_equal(r.mesh_faces, two.mesh_faces)
        np.testing.assert_array_equal(r.cloud.points, two.cloud.points)
        with self.assertRaises(slampost.ParameterError) as e:
            slampost.upsample(pts, "mesh")
        self.assertIn("needs the keyframe trajectory", str(e.exception))

    def test_the_edge_trim_keeps_source_and_cloud_aligned(self):
        c = random_cloud(800)
        plain = slampost.upsample(c, "voxel-grid-dilation", iterations=2, margin=0.5)
        t = slampost.upsample(c, "voxel-grid-dilation", iterations=2, margin=0.5, trim_edges=True)
        self.assertLess(len(t.cloud), len(plain.cloud))
        self.assertEqual(len(t.source), len(t.cloud))
        # each kept output is one of the plain outputs, with the same source point
        where = {tuple(p): s
                 for p, s in zip(np.asarray(plain.cloud.points).tolist(), plain.source)}
        for p, s in zip(np.asarray(t.cloud.points).tolist(), t.source):
            self.assertEqual(where[tuple(p)], s)

    def test_numpy_scalars_and_wrong_types(self):
        a = slampost.filter("statistical", random_cloud(300), k=np.int64(8), std=np.float32(1.5))
        b = slampost.filter("statistical", random_cloud(300), k=8, std=1.5)
        np.testing.assert_array_equal(a.kept, b.kept)
        for bad in ({"k": np.array([1, 2])}, {"k": np.True_}, {"negative": 1}, {"k": "8"}):
            with self.assertRaises(slampost.ParameterError):
                slampost.filter("statistical", random_cloud(300), **bad)

    def test_relative_lengths_resolve_against_the_spacing(self):
        r = slampost.filter("radius", random_cloud(), radius="4x", min_neighbors=1)
        self.assertGreater(r.median_spacing, 0)
        self.assertAlmostEqual(r.parameters["radius"], 4 * r.median_spacing)

    def test_the_registry_lists_every_stage(self):
        types = {t["name"]: t for t in slampost.stage_types()}
        for name in ("statistical", "radius", "trajectory-clearance", "voxel-grid-dilation"):
            self.assertIn(name, types)
        k = next(p for p in types["statistical"]["params"] if p["name"] == "k")
        self.assertEqual(k["type"], "integer")
        self.assertEqual(k["default"], 50)
        chain = [s["type"] for s in slampost.default_chain()]
        self.assertEqual(chain[0], "statistical")

    def test_python_runs_while_the_library_computes(self):
        # With the GIL held during a call, the main thread would not run at all meanwhile.
        pts = slampost.Cloud(random_cloud(60000))
        done = threading.Event()

        def work():
            slampost.upsample(pts, "voxel-grid-dilation", threads=1, iterations=3)
            done.set()

        t = threading.Thread(target=work)
        t0 = time.perf_counter()
        t.start()
        ticks = 0
        while not done.is_set():
            ticks += 1
            time.sleep(0.0005)
        t.join()
        if time.perf_counter() - t0 > 0.1:  # a call long enough to tell
            self.assertGreater(ticks, 5)

    def test_two_threads_filter_at_once_in_the_time_of_one(self):
        # The GIL is released while the library computes: two Python threads calling a
        # one-thread filter at once take about the time of one call on a 2-core machine
        # (about twice with the GIL held). Best of 3 against noise.
        if len(os.sched_getaffinity(0)) < 2:
            self.skipTest("needs 2 cores")
        cloud = slampost.Cloud(random_cloud(300000))
        blob = os.urandom(1 << 27)

        def hashing():  # hashlib releases the GIL over large buffers: the machine's own ratio
            hashlib.sha256(blob).digest()

        def call():
            slampost.filter("statistical", cloud, k=30, threads=1)

        def timed(f, n):
            best = float("inf")
            for _ in range(3):
                ts = [threading.Thread(target=f) for _ in range(n)]
                t0 = time.perf_counter()
                for t in ts:
                    t.start()
                for t in ts:
                    t.join()
                best = min(best, time.perf_counter() - t0)
            return best

        free = timed(hashing, 2) / timed(hashing, 1)
        one, two = timed(call, 1), timed(call, 2)
        free = max(free, timed(hashing, 2) / timed(hashing, 1))
        if free > 1.3:  # another process holds a core: the timing says nothing
            self.skipTest(f"no second core free (two GIL-free hashes at once: {free:.2f}x one)")
        self.assertLess(two, 1.5 * one, f"one call {one:.3f} s, two at once {two:.3f} s")


class AlignEvaluateTest(unittest.TestCase):
    def test_a_known_similarity_is_recovered(self):
        n = 50
        rng = np.random.default_rng(3)
        ref = rng.uniform(-2, 2, size=(n, 3))
        R = rotation([1, 2, 3], 0.7)
        s, t = 2.5, np.array([1.0, -2.0, 0.5])
        est = ((ref - t) @ R) / s  # ref = s R est + t
        stamps = np.arange(n) * 0.1
        a = slampost.align(est=slampost.Trajectory(est, stamps=stamps), gt=slampost.Trajectory(ref, stamps=stamps))
        self.assertEqual(a.pairs, n)
        self.assertAlmostEqual(a.scale, s, places=9)
        np.testing.assert_allclose(a.rotation, R, atol=1e-9)
        np.testing.assert_allclose(a.translation, t, atol=1e-9)
        self.assertLess(a.rmse, 1e-9)
        T = a.transform
        np.testing.assert_allclose((T[:3, :3] @ est.T).T + T[:3, 3], ref, atol=1e-9)
        moved = a.apply(slampost.Cloud(est))
        np.testing.assert_allclose(moved.points, ref, atol=1e-5)
        self.assertEqual(a.to_dict()["pairs"], n)
        # per axis: reference = diag(axis_scale) s R est + t, and transform says the same
        axis = np.array([1.0, 1.3, 0.8])
        est2 = ((ref - t) / axis) @ R / s
        p = slampost.align(est=slampost.Trajectory(est2, stamps=stamps), gt=slampost.Trajectory(ref, stamps=stamps),
                           method="per-axis")
        T = p.transform
        np.testing.assert_allclose((T[:3, :3] @ est2.T).T + T[:3, 3], p.apply(slampost.Cloud(est2)).points,
                                   atol=1e-4)

    def test_euroc_ape_matches_the_reference_values(self):
        d = os.path.join(data_dir(), "euroc_v101_orbslam2_stereo")
        if not os.path.isdir(d):
            self.skipTest("shared data not found (set SLAMPOST_DATA)")
        gt = os.path.join(d, "V101_leftcam_gt_tum.txt")
        a = slampost.align(est=os.path.join(d, "FrameTrajectory_TUM_Format.txt"), gt=gt, method="sim3")
        # shared/data/README.md: Sim(3), 1104 pairs, rmse 0.071895, scale 1.006817
        self.assertEqual(a.pairs, 1104)
        self.assertAlmostEqual(a.rmse, 0.071895, places=6)
        self.assertAlmostEqual(a.scale, 1.006817, places=6)
        a = slampost.align(est=os.path.join(d, "FrameTrajectory_TUM_Format.txt"), gt=gt, method="se3")
        self.assertAlmostEqual(a.rmse, 0.073005, places=6)

    def test_evaluate_on_an_analytic_plane(self):
        g = np.stack(np.meshgrid(np.linspace(0, 1, 41), np.linspace(0, 1, 41)), -1).reshape(-1, 2)
        ref = np.c_[g, np.zeros(len(g))]
        e = slampost.evaluate(ref, ref, taus=[0.01])
        self.assertEqual(e.accuracy_mean, 0.0)
        self.assertAlmostEqual(e.fscore[0.01], 1.0)
        shifted = ref + [0, 0, 0.02]
        e = slampost.evaluate(shifted, ref, taus=[0.01, 0.03])
        np.testing.assert_allclose(e.accuracy, 0.02, rtol=1e-5)
        self.assertAlmostEqual(e.fscore[0.01], 0.0)
        self.assertAlmostEqual(e.fscore[0.03], 1.0)
        self.assertAlmostEqual(e.to_dict()["accuracy_mean"], 0.02, places=6)


class PipelineTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.sim = slampost.simulate("fr2-desk", seed=3)

    def test_simulate_is_deterministic(self):
        again = slampost.simulate("fr2-desk", seed=3, threads=1)
        np.testing.assert_array_equal(again.map.points, self.sim.map.points)
        self.assertEqual(self.sim.scenario["seed"], 3)

    def test_process_matches_the_cli(self):
        s = self.sim
        r = slampost.process(s.map, s.keyframes, s.groundtruth, s.reference,
                             config={"evaluate": {"tau": [0.02, 0.05]}})
        summary = r.summary
        self.assertEqual(summary["final"]["points"], len(r.map))
        self.assertEqual(summary["raw"]["points"], len(s.map))
        self.assertIsNotNone(r.octomap)
        cli = os.environ.get("SLAMPOST_CLI")
        if not cli:
            self.skipTest("SLAMPOST_CLI not set: the CLI comparison needs the built slampost")
        with tempfile.TemporaryDirectory() as d:
            s.write(os.path.join(d, "sim"))
            out = subprocess.run(
                [cli, "process", "--map", f"{d}/sim/map.ply", "--keyframes", f"{d}/sim/keyframes.txt",
                 "--gt", f"{d}/sim/groundtruth_trajectory.txt", "--reference", f"{d}/sim/reference.ply",
                 "--out", f"{d}/out", "--tau", "0.02", "--tau", "0.05", "--no-report", "-q", "--json"],
                check=True, capture_output=True, text=True).stdout
            c = json.loads(out)
            back = slampost.read_cloud(f"{d}/out/map.ply")
            r.octomap.write(f"{d}/py.bt")
            with open(f"{d}/py.bt", "rb") as a, open(f"{d}/out/map.bt", "rb") as b:
                self.assertEqual(a.read(), b.read())  # the same octree, byte for byte
        self.assertEqual(c["final"]["points"], summary["final"]["points"])
        self.assertAlmostEqual(c["final"]["deviation_pct"], summary["final"]["deviation_pct"], places=9)
        self.assertEqual(c["final"]["per_tau"], summary["final"]["per_tau"])
        np.testing.assert_array_equal(back.points, r.map.points)

    def test_process_with_the_mesh_stage_writes_and_returns_its_surface(self):
        s = self.sim
        cfg = {"octomap": {"enabled": False}, "chain": [{"statistical": {"k": 50, "std": 1.8}},
                                                         {"mesh": {}}]}
        with tempfile.TemporaryDirectory() as d:
            r = slampost.process(s.map, s.keyframes, s.groundtruth, s.reference, config=cfg,
                                 out=os.path.join(d, "out"))
            with open(os.path.join(d, "out", "mesh.ply"), "rb") as f:
                header = f.read(600).split(b"end_header")[0].decode()
        self.assertIn("element face %d\n" % len(r.mesh_faces), header)
        self.assertIn("element vertex %d\n" % len(r.mesh_vertices), header)
        self.assertGreater(len(r.mesh_faces), 1000)
        self.assertEqual(r.mesh_vertices.shape[1], 3)
        stage = [x for x in r.summary["stages"] if x["stage"] == "upsample:mesh"][0]
        self.assertEqual(stage["statistics"]["mesh_faces"], len(r.mesh_faces))
        plain = slampost.process(s.map, s.keyframes, config={"octomap": {"enabled": False}})
        self.assertIsNone(plain.mesh_faces)

    def test_the_studys_deviation_through_the_keyframes_images(self):
        s = self.sim
        cam = s.scenario["camera"]
        cfg = {"octomap": {"enabled": False}, "chain": [{"statistical": {"k": 50, "std": 1.8}}]}
        r = slampost.process(s.map, s.keyframes, s.groundtruth, s.reference, config=cfg, camera=cam)
        study = r.summary["final"]["study_deviation"]
        self.assertGreater(study["correspondences"], len(r.map))
        self.assertEqual(len(study["deviation_pct"]), 4)
        direct = slampost.evaluate_projective(r.map, s.reference, r.keyframes, cam, threads=1)
        self.assertEqual(direct["correspondences"], study["correspondences"])
        self.assertEqual(direct["mean_abs"], study["mean_abs"])
        self.assertNotIn("study_deviation",
                         slampost.process(s.map, s.keyframes, s.groundtruth, s.reference,
                                          config=cfg).summary["final"])
        with self.assertRaisesRegex(slampost.ParameterError, "missing 'cy'"):
            slampost.evaluate_projective(r.map, s.reference, r.keyframes,
                                         {k: v for k, v in cam.items() if k != "cy"})

    def test_config_errors_name_the_key(self):
        s = self.sim
        with self.assertRaises(slampost.ParameterError) as e:
            slampost.process(s.map, s.keyframes, config={"evaluate": {"taus": [0.1]}})
        self.assertIn("unknown key 'taus'", str(e.exception))
        with self.assertRaises(slampost.ParameterError) as e:
            slampost.process(s.map, s.keyframes, config="chain:\n  - statistcal: {k: 3}\n")
        self.assertIn("<config text>:2", str(e.exception))
        self.assertIn("unknown stage 'statistcal'", str(e.exception))

    def test_octomap_round_trip(self):
        s = self.sim
        o = slampost.octomap(s.map, 0.05, keyframes=s.keyframes)
        st = o.stats()
        self.assertGreater(st["occupied_leaves"], 0)
        self.assertGreater(st["free_leaves"], 0)
        p = s.map.points[0].astype(float)
        self.assertEqual(o.state(p), "occupied")
        with tempfile.TemporaryDirectory() as d:
            for name in ("m.bt", "m.ot"):
                o.write(os.path.join(d, name))
                self.assertEqual(slampost.OctoMap.read(os.path.join(d, name)).stats()["leaves"], st["leaves"])
            with self.assertRaises(slampost.ParameterError):
                o.write(os.path.join(d, "m.txt"))

    def test_octomap_resolution_as_a_multiple_of_the_spacing(self):
        # "2x" is twice the median nearest-neighbour spacing, as lengths are everywhere else: a grid
        # of step 0.1 has spacing 0.1.
        g = np.arange(10) * 0.1
        grid = slampost.Cloud(np.stack(np.meshgrid(g, g, g), axis=-1).reshape(-1, 3))
        o = slampost.octomap(grid, "2x", rays=False)
        self.assertAlmostEqual(o.resolution, 0.2, places=6)
        self.assertEqual(slampost.octomap(grid, o.resolution, rays=False).stats(), o.stats())
        for bad in ("-1x", "x", "two", True, [1]):
            with self.subTest(bad=bad), self.assertRaises(slampost.ParameterError):
                slampost.octomap(grid, bad, rays=False)

    def test_align_takes_keywords_only(self):
        # Two trajectories in either order look alike to a function: est= and gt= say which is which.
        n = 20
        stamps = np.arange(n) * 0.1
        rng = np.random.default_rng(5)
        xyz = rng.uniform(-1, 1, size=(n, 3))
        gt = slampost.Trajectory(2.0 * xyz, stamps=stamps)
        est = slampost.Trajectory(xyz, stamps=stamps)
        with self.assertRaises(TypeError):
            slampost.align(gt, est)
        a = slampost.align(est=est, gt=gt)
        self.assertAlmostEqual(a.scale, 2.0, places=9)  # gt = 2 est
        self.assertAlmostEqual(slampost.align(est=gt, gt=est).scale, 0.5, places=9)

    def test_sweep_scores_every_combination(self):
        cfg = {"datasets": [{"preset": "fr2-desk", "seed": 3}],
               "chain": [{"one-of": ["none", {"statistical": {"k": [10, 50]}}]},
                         {"one-of": ["none", {"voxel-grid-dilation": {"iterations": 1}}]}],
               "evaluate": {"tau": [0.02]}}
        r = slampost.sweep(cfg)
        self.assertEqual(len(r.rows), 6)
        self.assertTrue(r.csv.startswith("combination,id,dataset"))
        raw = r.rows[0]
        self.assertEqual(raw["points"], len(self.sim.map))
        with self.assertRaises(slampost.ParameterError):
            slampost.sweep({"datasets": []})



class EsdfLoader(unittest.TestCase):
    def test_reads_the_layout_the_library_writes(self):
        import struct
        nx, ny, nz = 3, 4, 5
        vals = np.arange(nx * ny * nz, dtype="<f4") * 0.5
        vals[7] = np.inf
        data = b"SLPESDF1" + struct.pack("<3Q4d", nx, ny, nz, 0.1, -1.0, 2.0, 0.5) + vals.tobytes()
        with tempfile.TemporaryDirectory() as d:
            p = os.path.join(d, "esdf.bin")
            with open(p, "wb") as f:
                f.write(data)
            dist, info = slampost.load_esdf(p)
            self.assertEqual(dist.shape, (nz, ny, nx))
            self.assertEqual(info["shape"], (nx, ny, nz))
            self.assertAlmostEqual(info["resolution"], 0.1)
            np.testing.assert_array_equal(info["origin"], [-1.0, 2.0, 0.5])
            # x fastest: [k, j, i] is value i + nx (j + ny k)
            self.assertEqual(dist[1, 2, 0], vals[0 + nx * (2 + ny * 1)])
            self.assertTrue(np.isinf(dist.reshape(-1)[7]))
            with open(p, "wb") as f:
                f.write(data[:-4])
            with self.assertRaises(ValueError):
                slampost.load_esdf(p)

if __name__ == "__main__":
    unittest.main()
