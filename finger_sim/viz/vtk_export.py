"""VTK XML export of a run (ParaView time series), written by hand (no vtk dependency).

    export_vtk(run_dir) -> DIR/vtk/<body>_<k>.vtp   posed bone mesh of every body with a mesh,
                                                   world mm, for sample k (CSV row index)
                           DIR/vtk/elements_<k>.vtp one polyline cell per element (via points,
                                                   world mm) with cell data force_N, length_mm,
                                                   strain and element_id
                           DIR/vtk/run.pvd          collection: timestep = t_s, one part per file kind

Open run.pvd in ParaView. Files are PolyData ("ascii", or inline base64 "binary" with a
UInt32 byte-count header).
"""
from __future__ import annotations

import base64
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from . import element_points, load_run_data, load_run_model, posed_vertices, sample_indices

_VTK_TYPE = {("f", 8): "Float64", ("f", 4): "Float32", ("i", 4): "Int32", ("i", 8): "Int64"}


def _data_array(a, name=None, ncomp=None, binary=False, indent="        ") -> str:
    a = np.ascontiguousarray(a)
    if a.dtype.kind == "f":
        a = a.astype("<f8")
    elif a.dtype.kind in "iu":
        a = a.astype("<i4") if (a.size == 0 or np.abs(a).max() < 2 ** 31) else a.astype("<i8")
    attrs = f'type="{_VTK_TYPE[a.dtype.kind, a.dtype.itemsize]}"'
    if name is not None:
        attrs += f" Name={quoteattr(name)}"
    if ncomp is not None:
        attrs += f' NumberOfComponents="{ncomp}"'
    if binary:
        raw = a.tobytes()
        body = base64.b64encode(np.uint32(len(raw)).tobytes() + raw).decode("ascii")
        return f'{indent}<DataArray {attrs} format="binary">{body}</DataArray>\n'
    flat = a.ravel()
    if a.dtype.kind == "f":
        text = " ".join(repr(float(v)) for v in flat)
    else:
        text = " ".join(str(int(v)) for v in flat)
    return f'{indent}<DataArray {attrs} format="ascii">{text}</DataArray>\n'


def polydata_xml(points, polys=None, lines=None, cell_data=None, time=None, binary=False,
                 comment: str | None = None) -> str:
    """A VTK XML PolyData document. `polys` (F, 3) triangles or `lines` (list of index
    arrays, one polyline cell each); `cell_data` {name: (ncell,) array}."""
    points = np.asarray(points, float).reshape(-1, 3)
    npoly = 0 if polys is None else len(polys)
    nline = 0 if lines is None else len(lines)
    out = ['<?xml version="1.0"?>\n']
    if comment:
        out.append("<!-- " + comment.replace("--", "- -") + " -->\n")
    out.append('<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt32">\n')
    out.append("  <PolyData>\n")
    if time is not None:
        out.append("    <FieldData>\n")
        out.append(_data_array(np.array([float(time)]), "TimeValue", binary=binary, indent="      ")
                   .replace("<DataArray ", '<DataArray NumberOfTuples="1" ', 1))
        out.append("    </FieldData>\n")
    out.append(f'    <Piece NumberOfPoints="{len(points)}" NumberOfVerts="0" NumberOfLines="{nline}" '
               f'NumberOfStrips="0" NumberOfPolys="{npoly}">\n')
    out.append("      <Points>\n")
    out.append(_data_array(points, "Points", 3, binary))
    out.append("      </Points>\n")
    if cell_data:
        first = next(iter(cell_data))
        out.append(f"      <CellData Scalars={quoteattr(first)}>\n")
        for name, vals in cell_data.items():
            out.append(_data_array(np.asarray(vals), name, 1, binary))
        out.append("      </CellData>\n")
    if nline:
        conn = np.concatenate([np.asarray(c, int) for c in lines])
        offs = np.cumsum([len(c) for c in lines])
        out.append("      <Lines>\n")
        out.append(_data_array(conn, "connectivity", binary=binary))
        out.append(_data_array(offs, "offsets", binary=binary))
        out.append("      </Lines>\n")
    if npoly:
        polys = np.asarray(polys, int)
        out.append("      <Polys>\n")
        out.append(_data_array(polys.ravel(), "connectivity", binary=binary))
        out.append(_data_array(np.arange(1, npoly + 1) * polys.shape[1], "offsets", binary=binary))
        out.append("      </Polys>\n")
    out.append("    </Piece>\n  </PolyData>\n</VTKFile>\n")
    return "".join(out)


def _write(path: Path, text: str):
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def export_vtk(run_dir, out_dir=None, every: int = 1, binary: bool = False, model=None) -> dict:
    """Write the VTK time series of a run folder. Returns {"pvd": path, "files": [paths]}."""
    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir / "vtk"
    out.mkdir(parents=True, exist_ok=True)
    model = load_run_model(run_dir) if model is None else model
    data = load_run_data(run_dir, model)
    bodies = [b for b in range(model.nbody) if model.body_mesh[b] >= 0]
    nelem = len(model.elem_names)
    elem_part = "elements" if "elements" not in model.body_names else "elements_paths"
    parts = [model.body_names[b] for b in bodies] + ([elem_part] if nelem else [])
    datasets, files = [], []
    note = "elements (cell order): " + ", ".join(f"{i} {n}" for i, n in enumerate(model.elem_names))
    for k in sample_indices(data.n, every):
        t = float(data.t[k])
        for b in bodies:
            mesh = model.mesh_user[model.body_mesh[b]]
            V = posed_vertices(model, data, b, k)
            name = f"{model.body_names[b]}_{k}.vtp"
            _write(out / name, polydata_xml(V, polys=np.asarray(mesh.faces), time=t, binary=binary,
                                            comment=f"{model.body_names[b]} at t = {t!r} s, world mm"))
            datasets.append((t, parts.index(model.body_names[b]), name))
            files.append(out / name)
        if nelem:
            pts, lines, start = [], [], 0
            for e in range(nelem):
                P = element_points(model, data, e, k)
                pts.append(P)
                lines.append(np.arange(start, start + len(P)))
                start += len(P)
            force = np.nan_to_num(data.elem_force[k])
            cd = {"force_N": force, "length_mm": np.nan_to_num(data.elem_length[k]),
                  "strain": np.nan_to_num(data.elem_strain[k]),
                  "element_id": np.arange(nelem, dtype=np.int32)}
            name = f"{elem_part}_{k}.vtp"
            _write(out / name, polydata_xml(np.vstack(pts), lines=lines, cell_data=cd, time=t,
                                            binary=binary, comment=note))
            datasets.append((t, parts.index(elem_part), name))
            files.append(out / name)
    pvd = ['<?xml version="1.0"?>\n',
           "<!-- parts: " + ", ".join(f"{i} {p}" for i, p in enumerate(parts)) + " -->\n",
           '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n', "  <Collection>\n"]
    for t, part, name in datasets:
        pvd.append(f'    <DataSet timestep="{t!r}" group="" part="{part}" file={quoteattr(name)}/>\n')
    pvd.append("  </Collection>\n</VTKFile>\n")
    _write(out / "run.pvd", "".join(pvd))
    return {"pvd": out / "run.pvd", "files": files, "dir": out}


def read_vtp(path) -> dict:
    """Parse a .vtp written by this module (ascii or binary) back into arrays:
    {"points": (n, 3), "polys": (F, k) or None, "lines": [index arrays], "cell_data": {...},
    "time": float | None}. For tests and quick checks; not a general VTK reader."""
    import xml.etree.ElementTree as ET
    root = ET.parse(path).getroot()

    def arr(el):
        dt = {"Float64": "<f8", "Float32": "<f4", "Int32": "<i4", "Int64": "<i8"}[el.get("type")]
        if el.get("format") == "binary":
            raw = base64.b64decode((el.text or "").strip())
            n = int(np.frombuffer(raw[:4], "<u4")[0])
            a = np.frombuffer(raw[4:4 + n], dt)
        else:
            a = np.array((el.text or "").split(), dtype=dt)
        nc = int(el.get("NumberOfComponents", 1))
        return a.reshape(-1, nc) if nc > 1 else a

    piece = root.find("PolyData/Piece")
    res = {"points": arr(piece.find("Points/DataArray")), "polys": None, "lines": [], "cell_data": {},
           "time": None}
    tv = root.find("PolyData/FieldData/DataArray[@Name='TimeValue']")
    if tv is not None:
        res["time"] = float(arr(tv)[0])
    for kind in ("Polys", "Lines"):
        el = piece.find(kind)
        if el is None:
            continue
        conn = arr(el.find("DataArray[@Name='connectivity']"))
        offs = arr(el.find("DataArray[@Name='offsets']"))
        cells = np.split(conn, offs[:-1])
        if kind == "Polys":
            res["polys"] = np.array(cells)
        else:
            res["lines"] = cells
    cd = piece.find("CellData")
    if cd is not None:
        for el in cd.findall("DataArray"):
            res["cell_data"][el.get("Name")] = arr(el)
    return res
