# Generates crates/arcmap-core/tests/data/thin_skimage.txt (scikit-image thin
# results); run once, the output is committed, Python is not needed for tests.
import numpy as np, skimage
from skimage.morphology import thin
rng = np.random.default_rng(2024)
pats = {}
a = np.zeros((9, 14), bool); a[3:6, 1:13] = 1; pats["thick_line"] = a
a = np.zeros((12, 16), bool); a[2:10, 2:14] = 1; pats["filled_rectangle"] = a
a = np.zeros((7, 7), bool); a[1:-1, 2:-2] = 1; a[0, 1] = 1; pats["skimage_doc_square"] = a
a = np.zeros((15, 15), bool); a[6:9, 1:14] = 1; a[1:14, 6:9] = 1; pats["thick_cross"] = a
yy, xx = np.mgrid[:21, :21]; r = np.hypot(yy - 10, xx - 10); pats["ring"] = (r > 4) & (r < 8)
pats["disc"] = r < 9
# thick arcs like an arc map (two overlapping annuli sectors)
yy, xx = np.mgrid[:40, :60]
r1 = np.hypot(yy - 45, xx - 20); r2 = np.hypot(yy - 50, xx - 40)
arcs = ((r1 > 28) & (r1 < 31) & (xx < 45)) | ((r2 > 30) & (r2 < 32.5) & (xx > 10))
pats["arc_bands"] = arcs
for i, p in enumerate([0.35, 0.5, 0.65]):
    pats[f"random_{i}"] = rng.random((17, 70)) < p
pats["edge_touching"] = rng.random((10, 66)) < 0.7
out = []
out.append(f"# scikit-image {skimage.__version__} morphology.thin(image, max_num_iter=N) results.")
out.append("# Format: 'case NAME N' (N = iterations, inf = to convergence), the input rows,")
out.append("# a line '->', the output rows, a blank line. '#' = 1, '.' = 0; row 0 on top.")
fmt = lambda m: ["".join("#" if v else "." for v in row) for row in m]
for name, img in pats.items():
    for n in [1, 2, 4, None]:
        res = thin(img, max_num_iter=n)
        out.append(f"case {name} {n if n else 'inf'}")
        out += fmt(img); out.append("->"); out += fmt(res); out.append("")
open("crates/arcmap-core/tests/data/thin_skimage.txt", "w").write("\n".join(out))
