"""One chain, every front end, the same map (issue 49): `process` with a chain: file, the sweep
(one row), the CLI commands `filter` and `upsample` in sequence, and Python (filter / upsample
and process) spell the stages the same way and give the same map, byte for byte where a file is
written. Needs SLAMPOST_CLI (set by ctest)."""

import json
import os
import subprocess
import tempfile
import unittest

import numpy as np

import slampost

CLI = os.environ.get("SLAMPOST_CLI")

# The example: statistical (k 50, std 1.8), radius (6x, 2), voxel-grid dilation (8x, 1x,
# 3 iterations).
CHAIN = [
    ("statistical", {"k": 50, "std": 1.8}),
    ("radius", {"radius": "6x", "min_neighbors": 2}),
    ("voxel-grid-dilation", {"search_radius": "8x", "voxel_size": "1x", "iterations": 3}),
]


def yaml_entry(name, params):
    return name + ": {" + ", ".join(f"{k}: {v}" for k, v in params.items()) + "}"


CHAIN_YAML = "chain:\n" + "".join(f"  - {yaml_entry(n, p)}\n" for n, p in CHAIN)


def options(params):
    out = []
    for k, v in params.items():
        out += ["--" + k.replace("_", "-"), str(v)]
    return out


def run(*args):
    p = subprocess.run([CLI, *map(str, args), "--json"], check=True, capture_output=True, text=True)
    return json.loads(p.stdout)


def read_bytes(path):
    with open(path, "rb") as f:
        return f.read()


@unittest.skipUnless(CLI, "SLAMPOST_CLI not set: these tests need the built slampost")
class SameChainTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        d = cls.d = cls.tmp.name
        subprocess.run([CLI, "simulate", "--preset", "lab-flight", "--seed", "1", "--out", f"{d}/sim", "-q"],
                       check=True)
        # In the reference's frame first, so that every front end evaluates the same map.
        subprocess.run([CLI, "align", "--est", f"{d}/sim/keyframes.txt", "--gt", f"{d}/sim/groundtruth_trajectory.txt",
                        "--map", f"{d}/sim/map.ply", "-o", f"{d}/aligned.ply", "-q"], check=True)
        cls.map, cls.ref = f"{d}/aligned.ply", f"{d}/sim/reference.ply"
        with open(f"{d}/chain.yaml", "w") as f:
            f.write(CHAIN_YAML)
        cls.summary = run("process", "--map", cls.map, "--reference", cls.ref, "--out", f"{d}/process",
                          "--config", f"{d}/chain.yaml", "--tau", "0.02", "--no-octomap", "--no-report", "-q")
        cls.process_map = read_bytes(f"{d}/process/map.ply")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_cli_commands_in_sequence(self):
        src = self.map
        for i, (name, params) in enumerate(CHAIN):
            out = f"{self.d}/cli{i}.ply"
            if name == "voxel-grid-dilation":
                run("upsample", src, out, "--method", name, *options(params), "-q")
            else:
                run("filter", name, src, out, *options(params), "-q")
            src = out
        self.assertEqual(read_bytes(src), self.process_map)

    def test_python_stages_in_sequence(self):
        cloud = slampost.read_cloud(self.map)
        for name, params in CHAIN:
            if name == "voxel-grid-dilation":
                cloud = slampost.upsample(cloud, name, **params).cloud
            else:
                cloud = slampost.filter(name, cloud, **params).cloud
        slampost.write_cloud(f"{self.d}/python.ply", cloud)
        self.assertEqual(read_bytes(f"{self.d}/python.ply"), self.process_map)

    def test_python_process(self):
        r = slampost.process(self.map, reference=self.ref, config=CHAIN_YAML)
        slampost.write_cloud(f"{self.d}/python-process.ply", r.map)
        self.assertEqual(read_bytes(f"{self.d}/python-process.ply"), self.process_map)

    def test_python_process_writes_the_same_folder(self):
        # process(out=...) and `slampost process --out` write with the same library writer.
        slampost.process(self.map, reference=self.ref, config=CHAIN_YAML + "octomap: {enabled: false}\n",
                         out=f"{self.d}/pyfolder", report=False)
        self.assertEqual(sorted(os.listdir(f"{self.d}/pyfolder")), sorted(os.listdir(f"{self.d}/process")))
        for name in ("map.ply", "removed.ply"):
            self.assertEqual(read_bytes(f"{self.d}/pyfolder/{name}"), read_bytes(f"{self.d}/process/{name}"), name)
        with open(f"{self.d}/pyfolder/summary.json") as f:
            summary = json.load(f)
        self.assertEqual(summary["final"]["points"], self.summary["final"]["points"])
        self.assertEqual(summary["final"]["deviation_pct"], self.summary["final"]["deviation_pct"])
        self.assertEqual(summary["input"]["map"], os.path.abspath(self.map))

    def test_sweep_row(self):
        config = {"datasets": [{"map": self.map, "reference": self.ref}],
                  "chain": [{n: p} for n, p in CHAIN], "evaluate": {"tau": [0.02]}}
        rows = slampost.sweep(config).rows
        self.assertEqual(len(rows), 1)
        final = self.summary["final"]
        self.assertEqual(rows[0]["points"], final["points"])
        self.assertEqual(rows[0]["deviation_pct"], final["deviation_pct"])

    def test_the_older_form_is_refused_with_the_chain(self):
        with open(f"{self.d}/old.yaml", "w") as f:
            f.write("filters:\n  - statistical: {k: 50, std: 1.8}\n  - radius: {radius: 6x, min_neighbors: 2}\n"
                    "upsample: {method: voxel-grid-dilation, search_radius: 8x, voxel_size: 1x, iterations: 3}\n")
        p = subprocess.run([CLI, "process", "--map", self.map, "--out", f"{self.d}/old", "--config",
                            f"{self.d}/old.yaml"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("chain:\n  - statistical: {std: 1.8}\n  - radius: {radius: 6x, min_neighbors: 2}\n", p.stderr)
        self.assertIn("trim_edges: true", p.stderr)  # what the older upsample: kept of the default
        self.assertFalse(os.path.exists(f"{self.d}/old"))


if __name__ == "__main__":
    unittest.main()
