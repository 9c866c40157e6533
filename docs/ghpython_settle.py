"""Mason Settle for Rhino 6 (no Hops): a GhPython component that POSTs the same JSON as Hops.

Component inputs (set their type hints in the GhPython component):
    planes   : list access, Plane   -- box centre planes (model units)
    sizes    : list access, Vector3d -- box sizes along each plane's X, Y, Z (one serves all)
    seconds  : item access, float   -- seconds to simulate (default 5)
    url      : item access, str     -- the server, default http://127.0.0.1:8000
Outputs: settled (planes), displacements (model units), stable (bool), first_movers (ints), report (str).

Start the server first: `mason serve --port 8000`. Runs on IronPython 2.7 (Rhino 6) and CPython.
"""
import json

try:  # IronPython 2.7 in Rhino 6
    import urllib2 as _request
except ImportError:  # CPython 3 (Rhino 8's Python 3 component)
    import urllib.request as _request

import Rhino
import Rhino.Geometry as rg


def _xyz(v):
    return {"X": v.X, "Y": v.Y, "Z": v.Z}


def _plane_item(p):
    data = json.dumps({"Origin": _xyz(p.Origin), "XAxis": _xyz(p.XAxis), "YAxis": _xyz(p.YAxis), "ZAxis": _xyz(p.ZAxis)})
    return {"type": "Rhino.Geometry.Plane", "data": data}


def _numbers(values):
    return [{"type": "System.Double", "data": repr(float(v))} for v in values]


def _tree(name, items):
    return {"ParamName": name, "InnerTree": {"{0}": items}}


def _outputs(answer, name):
    for tree in answer["values"]:
        if tree["ParamName"] == name:
            items = []
            for branch in tree["InnerTree"].values():
                items.extend(item["data"] for item in branch)
            return items
    return []


def _plane(data):
    d = json.loads(data)
    o, x, y = d["Origin"], d["XAxis"], d["YAxis"]
    return rg.Plane(rg.Point3d(o["X"], o["Y"], o["Z"]), rg.Vector3d(x["X"], x["Y"], x["Z"]), rg.Vector3d(y["X"], y["Y"], y["Z"]))


units = str(Rhino.RhinoDoc.ActiveDoc.ModelUnitSystem)  # e.g. "Millimeters"
sizes = sizes or []
request = {
    "absolutetolerance": Rhino.RhinoDoc.ActiveDoc.ModelAbsoluteTolerance,
    "angletolerance": Rhino.RhinoDoc.ActiveDoc.ModelAngleToleranceDegrees,
    "modelunits": units,
    "dataversion": 7,
    "pointer": "settle",
    "values": [
        _tree("Planes", [_plane_item(p) for p in planes]),
        _tree("SizeX", _numbers(s.X for s in sizes)),
        _tree("SizeY", _numbers(s.Y for s in sizes)),
        _tree("SizeZ", _numbers(s.Z for s in sizes)),
        _tree("Seconds", _numbers([seconds or 5.0])),
    ],
}
body = json.dumps(request).encode("utf-8")
http = _request.Request((url or "http://127.0.0.1:8000") + "/solve", body, {"Content-Type": "application/json"})
try:
    answer = json.loads(_request.urlopen(http, timeout=300).read())
except Exception as e:  # an error answer is an HTTP 4xx or 5xx with {"errors": [...]}
    detail = e.read() if hasattr(e, "read") else str(e)
    raise Exception("Mason server: %s" % detail)

settled = [_plane(d) for d in _outputs(answer, "Planes")]
displacements = [float(d) for d in _outputs(answer, "Displacements")]
stable = _outputs(answer, "Stable") == ["true"]
first_movers = [int(d) for d in _outputs(answer, "FirstMovers")]
report = json.loads(_outputs(answer, "Report")[0])
