"""Load dem's VTK output with the real VTK readers (the `vtk` Python package).

Usage: vtk_check.py [--values] FILE.pvd|FILE.vtu|FILE.vtp ...

Each .pvd is parsed with VTK's XML parser and every data set it lists is loaded with the
reader of its type; .vtu and .vtp files are loaded directly. Prints one JSON object per data
set (file, type, points, cells, point and cell arrays with their component counts; with
`--values` also every point's coordinates and every point array's values, as read) and exits
with status 1 if any reader reports an error or warning, or a file does not load.
Used by runtime/tests/vtk_reader.rs; `.ci/run` installs the package (python3-vtk9).
"""

import json
import os
import sys

import vtk


class Errors:
    """Collects error and warning events of a VTK object."""

    def __init__(self):
        self.events = []

    def __call__(self, obj, event, *args):
        self.events.append(event)


def arrays(data):
    out = {}
    for i in range(data.GetNumberOfArrays()):
        a = data.GetArray(i)
        out[a.GetName()] = a.GetNumberOfComponents()
    return out


def values(data):
    out = {}
    for i in range(data.GetNumberOfArrays()):
        a = data.GetArray(i)
        out[a.GetName()] = [
            [a.GetComponent(t, c) for c in range(a.GetNumberOfComponents())]
            for t in range(a.GetNumberOfTuples())
        ]
    return out


WITH_VALUES = False


def load(path, problems):
    readers = {
        ".vtu": vtk.vtkXMLUnstructuredGridReader,
        ".vtp": vtk.vtkXMLPolyDataReader,
    }
    ext = os.path.splitext(path)[1]
    if ext not in readers:
        problems.append(f"{path}: no reader for {ext}")
        return None
    if not os.path.isfile(path):
        problems.append(f"{path}: missing")
        return None
    reader = readers[ext]()
    errors = Errors()
    reader.AddObserver("ErrorEvent", errors)
    reader.AddObserver("WarningEvent", errors)
    window = vtk.vtkStringOutputWindow()
    vtk.vtkOutputWindow.SetInstance(window)
    reader.SetFileName(path)
    reader.Update()
    text = window.GetOutput()
    out = reader.GetOutput()
    if errors.events or text.strip() or out is None:
        problems.append(f"{path}: the VTK reader rejected it: {text.strip()[:500]}")
        return None
    cells = out.GetNumberOfCells()
    item = {
        "file": path,
        "type": out.GetClassName(),
        "points": out.GetNumberOfPoints(),
        "cells": cells,
        "point_arrays": arrays(out.GetPointData()),
        "cell_arrays": arrays(out.GetCellData()),
    }
    if WITH_VALUES:
        pts = out.GetPoints()
        item["point_coords"] = [list(pts.GetPoint(k)) for k in range(out.GetNumberOfPoints())]
        item["point_values"] = values(out.GetPointData())
    return item


def collection(path, problems):
    parser = vtk.vtkXMLDataParser()
    errors = Errors()
    parser.AddObserver("ErrorEvent", errors)
    window = vtk.vtkStringOutputWindow()
    vtk.vtkOutputWindow.SetInstance(window)
    parser.SetFileName(path)
    if not parser.Parse() or errors.events:
        problems.append(f"{path}: not valid XML: {window.GetOutput().strip()[:500]}")
        return []
    root = parser.GetRootElement()
    if root is None or root.GetName() != "VTKFile" or root.GetAttribute("type") != "Collection":
        problems.append(f"{path}: not a VTK Collection file")
        return []
    coll = root.FindNestedElementWithName("Collection")
    if coll is None:
        problems.append(f"{path}: no <Collection>")
        return []
    out = []
    times = []
    for i in range(coll.GetNumberOfNestedElements()):
        ds = coll.GetNestedElement(i)
        if ds.GetName() != "DataSet":
            problems.append(f"{path}: unexpected <{ds.GetName()}>")
            continue
        try:
            times.append(float(ds.GetAttribute("timestep")))
        except (TypeError, ValueError):
            problems.append(f"{path}: a DataSet without a numeric timestep")
        f = ds.GetAttribute("file")
        item = load(os.path.join(os.path.dirname(path), f), problems)
        if item is not None:
            item["timestep"] = times[-1] if times else None
            item["series"] = path
            out.append(item)
    if times != sorted(times):
        problems.append(f"{path}: timesteps are not in order")
    return out


def main(paths):
    global WITH_VALUES
    if paths and paths[0] == "--values":
        WITH_VALUES = True
        paths = paths[1:]
    problems = []
    results = []
    for p in paths:
        if p.endswith(".pvd"):
            results.extend(collection(p, problems))
        else:
            item = load(p, problems)
            if item is not None:
                results.append(item)
    for r in results:
        print(json.dumps(r))
    for p in problems:
        print("error: " + p, file=sys.stderr)
    return 1 if problems or not results else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
