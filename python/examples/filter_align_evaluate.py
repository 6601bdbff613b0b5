#!/usr/bin/env python3
"""slampost from Python: a real ORB-SLAM2 map of EuRoC V1_01 filtered, aligned to its ground
truth and turned into an OctoMap; then a simulated map (which has an exact reference surface)
processed and evaluated. Hands the clouds to matplotlib and Open3D when they are installed.

    python3 python/examples/filter_align_evaluate.py [--data ../shared/data] [--out out/python-example]
"""

import argparse
import os

import numpy as np

import slampost


def real_map(data, out):
    d = os.path.join(data, "euroc_v101_orbslam2_stereo")
    if not os.path.isdir(d):
        print(f"no shared data at {d}: skipping the real map (set --data)")
        return
    cloud = slampost.read_cloud(os.path.join(d, "MapPoints.txt"))
    keyframes = slampost.read_trajectory(os.path.join(d, "KeyFrameTrajectory_TUM_Format.txt"))
    print(f"EuRoC V1_01: {len(cloud)} map points, {len(keyframes)} keyframes")
    # Two filters of the registry; lengths relative to the map's median spacing.
    stat = slampost.filter("statistical", cloud, k=50, std=1.8)
    rad = slampost.filter("radius", stat.cloud, radius="6x", min_neighbors=2)
    print(f"  statistical removed {len(stat.removed)}, radius removed {len(rad.removed)} "
          f"(radius {rad.parameters['radius']:.3f} m)")
    # Align the keyframes to the ground truth (Sim(3), as evo_ape -as) and move the map with them.
    ape = slampost.align(est=keyframes, gt=os.path.join(d, "V101_leftcam_gt_tum.txt"), method="sim3")
    print(f"  APE over {ape.pairs} keyframes: rmse {ape.rmse:.4f} m, scale {ape.scale:.4f}")
    world = ape.apply(rad.cloud)
    octree = slampost.octomap(world, resolution=0.1, keyframes=ape.apply(keyframes))
    st = octree.stats()
    print(f"  OctoMap 0.1 m: {st['occupied_leaves']} occupied, {st['free_leaves']} free leaves")
    os.makedirs(out, exist_ok=True)
    slampost.write_cloud(os.path.join(out, "euroc_filtered_world.ply"), world)
    octree.write(os.path.join(out, "euroc.bt"))
    return world


def simulated_map(out):
    sim = slampost.simulate("fr2-desk", seed=1)
    result = slampost.process(sim.map, sim.keyframes, sim.groundtruth, sim.reference,
                              config={"evaluate": {"tau": [0.02, 0.05]}})
    s = result.summary
    for name in ("raw", "final"):
        f = s[name]
        print(f"  {name:5s}: {f['points']:7d} points, deviation {f['deviation_pct']:.3f} %, "
              f"F@0.05 {f['per_tau'][1]['fscore']:.3f}")
    # The same score by hand, on the final map against the visible reference.
    e = slampost.evaluate(result.map, sim.reference, taus=[0.05], crop="box", crop_margin=0.1)
    print(f"  evaluate(): accuracy mean {e.accuracy_mean:.4f} m, median "
          f"{np.median(e.accuracy):.4f} m over {e.map_points} points")
    slampost.write_cloud(os.path.join(out, "fr2_desk_final.ply"), result.map)
    return result


def show(world, result, out):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plot (apt-get install python3-matplotlib)")
    else:
        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        if world is not None:
            p = world.points
            ax[0].scatter(p[:, 0], p[:, 1], s=0.5, c=p[:, 2], cmap="viridis")
            ax[0].set_title("EuRoC V1_01, filtered, top view (m)")
            ax[0].set_aspect("equal")
        acc = slampost.evaluate(result.map, result.raw_map, taus=[0.05]).accuracy
        ax[1].hist(acc, bins=60)
        ax[1].set_title("final map: distance to the raw map (m)")
        fig.savefig(os.path.join(out, "example.png"), dpi=100)
        print(f"  plot: {os.path.join(out, 'example.png')}")
    try:
        import open3d as o3d
    except ImportError:
        print("open3d (Python) not installed: the PLY files open in Open3D / CloudCompare")
    else:
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(result.map.points.astype(np.float64)))
        print(f"  Open3D: {pc}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = os.environ.get("SLAMPOST_SOURCE", os.path.join(os.path.dirname(__file__), "..", ".."))
    ap.add_argument("--data", default=os.environ.get("SLAMPOST_DATA", os.path.join(src, "..", "shared", "data")))
    ap.add_argument("--out", default="out/python-example")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    print(f"slampost {slampost.__version__}")
    world = real_map(a.data, a.out)
    print("simulated fr2-desk, seed 1 (exact reference):")
    result = simulated_map(a.out)
    show(world, result, a.out)


if __name__ == "__main__":
    main()
