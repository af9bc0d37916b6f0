"""Contact cost: the condyle-in-socket pair (ball ~5k triangles, socket ~10k, 0.05 mm
overlap). Prints the median microseconds of one `overlap_pieces` evaluation (full tree
descent, and with the descent cache of an earlier call reused, recorded 0.002 and 0.02 mm
away: the first call there, and calls repeated there, whose tested pairs' gaps the first one
re-based; exact overlap, the default, and the older 48 x 48 column grid) and, in the same
run, of one python-fcl all-contacts collide() on the same pair.

    python benchmarks/contact.py
"""

import time

import fcl
import numpy as np
import trimesh

from finger_sim.compile import primitive_mesh
from finger_sim.contact.geometry import ContactMesh, fcl_bvh
from finger_sim.contact.volume import MAX_PIECES, PIECE_COLS, new_leaf_cache, overlap_pieces
from _timing import median_seconds


def median_us(fn, n=50):
    return 1e6 * median_seconds(fn, n)


def main():
    ball = trimesh.creation.icosphere(subdivisions=4, radius=5.0)
    sock = primitive_mesh({"primitive": "socket", "radius": 8, "inner_radius": 5.3, "subdivisions": 4})
    A, B = ContactMesh.from_trimesh(ball), ContactMesh.from_trimesh(sock)
    print(f"ball {A.n_faces} triangles, socket {B.n_faces} triangles")
    out = np.zeros((MAX_PIECES, PIECE_COLS))
    diag = np.zeros(8, np.int64)
    aa, bb = A.arrays(), B.arrays()
    for overlap in (0.0, 0.01, 0.05):
        z = -(5.3 - 5.0) - overlap          # ball centre below the cavity centre
        t = np.array([0.0, 0.0, -z])        # socket frame origin in the ball frame
        for grid in (0, 48):
            us = median_us(lambda: overlap_pieces(aa, bb, np.eye(3), t, grid, out, diag, 0, *new_leaf_cache()))
            cached, first = [], []
            for moved in (0.002, 0.02):      # mm the socket moved since the cache was recorded
                cache = new_leaf_cache(0.05)
                overlap_pieces(aa, bb, np.eye(3), t + [moved, 0, 0], grid, out, diag, 0, *cache)  # records
                nrec = int(cache[1][0])
                snap = cache[0][:nrec].copy(), cache[1].copy()
                # the first call at the new pose: gaps as recorded (restored before each call)
                ts = []
                for _ in range(51):
                    cache[0][:nrec] = snap[0]
                    cache[1][:] = snap[1]
                    t0 = time.perf_counter()
                    overlap_pieces(aa, bb, np.eye(3), t, grid, out, diag, 0, *cache)
                    ts.append(time.perf_counter() - t0)
                first.append((1e6 * float(np.median(ts[1:])), int(diag[7])))
                # calls repeated at that pose (Newton iterates): the tested pairs' gaps are
                # re-based on it, so only the touching ones are tested again
                cached.append(median_us(lambda: overlap_pieces(aa, bb, np.eye(3), t, grid, out, diag, 0, *cache)))
            overlap_pieces(aa, bb, np.eye(3), t, grid, out, diag, 0, *cache)
            tested = diag[7]
            overlap_pieces(aa, bb, np.eye(3), t, grid, out, diag, 0, *new_leaf_cache())
            print(f"overlap {overlap:.2f} mm, {'exact' if grid == 0 else f'grid {grid}':>7s}: {us:8.1f} us per "
                  f"evaluation; descent cache reused, first call after a move of 0.002 / 0.02 mm "
                  f"{first[0][0]:7.1f} / {first[1][0]:7.1f} us ({first[0][1]} / {first[1][1]} pairs tested), "
                  f"repeated there {cached[0]:7.1f} / {cached[1]:7.1f} us "
                  f"({tested} of {int(cache[1][0])} recorded triangle pairs tested); "
                  f"V = {out[0, 0]:.7f} mm^3, x = {out[0, 13]:.5f} mm, node pairs {diag[0]}, leaf pairs {diag[1]}, "
                  f"crossing pairs {diag[2]}, local tris {diag[6]}")
    ma = fcl_bvh(ball.vertices, ball.faces)
    mb = fcl_bvh(sock.vertices, sock.faces)
    oa = fcl.CollisionObject(ma, fcl.Transform(np.eye(3), [0, 0, -0.35]))
    ob = fcl.CollisionObject(mb, fcl.Transform())
    req = fcl.CollisionRequest(num_max_contacts=100000, enable_contact=True)

    def collide():
        res = fcl.CollisionResult()
        fcl.collide(oa, ob, req, res)
        return res
    us_fcl = median_us(collide, n=20)
    print(f"python-fcl all-contacts collide at 0.05 mm: {us_fcl:9.1f} us ({len(collide().contacts)} contacts)")


if __name__ == "__main__":
    main()
