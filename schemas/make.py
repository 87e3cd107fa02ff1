#!/usr/bin/env python3
"""Writes the Foxglove schemas of packline's MCAP logs (schemas/foxglove.*.json). Python 3
standard library. (The packline.* schemas are derived from the Rust types that write the
messages: src/record/schemas.rs.)

    python3 schemas/make.py          # rewrite the files
    python3 schemas/make.py --check  # exit 1 if a file differs from what this script makes

Foxglove reads a channel's JSON schema to learn its fields, and its parser accepts only a plain
form: no `$ref` (every definition written out where it is used), a single `type` on every field
(or, for an enumeration of numbers, a `oneOf` of `const` values), and `items` on every array.
So this script builds each schema from small definitions and writes them out in full.

The `foxglove.*` schemas follow Foxglove's published message definitions (foxglove/schemas)
field for field: names, types, enumerations and required fields.
"""
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def obj(title, description, props, required=None):
    s = {"title": title, "description": description, "type": "object", "properties": props}
    s["required"] = list(props) if required is None else required
    return s


def typed(t, description=None, **extra):
    s = {"type": t}
    if description:
        s["description"] = description
    s.update(extra)
    return s


def num(d=None, **kw):
    return typed("number", d, **kw)


def integer(d=None, **kw):
    return typed("integer", d, **kw)


def string(d=None, **kw):
    return typed("string", d, **kw)


def boolean(d=None):
    return typed("boolean", d)


def array(items, d=None, **kw):
    return typed("array", d, items=items, **kw)


def with_description(s, d):
    s = dict(s)
    s["description"] = d
    return s


def enum_of_numbers(title, description, values):
    """Foxglove's form of an enumeration: a oneOf of named constants."""
    return {"title": title, "description": description,
            "oneOf": [{"title": name, "const": v, "description": d} for name, v, d in values]}


def string_enum(values, d=None):
    return typed("string", d, enum=values)


# --- Foxglove's building blocks -------------------------------------------------------------

def time(d):
    return {"type": "object", "title": "time", "description": d,
            "properties": {"sec": integer(minimum=0), "nsec": integer(minimum=0, maximum=999999999)},
            "required": ["sec", "nsec"]}


def duration(d):
    return {"type": "object", "title": "duration", "description": d,
            "properties": {"sec": integer(), "nsec": integer(minimum=0, maximum=999999999)},
            "required": ["sec", "nsec"]}


def vector3(d):
    return obj("foxglove.Vector3", d, {a: num(a + " component") for a in "xyz"})


def vector2(d):
    return obj("foxglove.Vector2", d, {a: num(a + " component") for a in "xy"})


def point3(d="A position in 3D space"):
    return obj("foxglove.Point3", d, {a: num(a + " coordinate") for a in "xyz"})


def quaternion(d="Orientation in 3D space"):
    return obj("foxglove.Quaternion", d, {a: num(a + " value") for a in "xyzw"})


def pose(d):
    return obj("foxglove.Pose", d, {"position": vector3("Position in 3D space"),
                                    "orientation": quaternion()})


def color(d):
    return obj("foxglove.Color", d, {"r": num("Red, 0 to 1"), "g": num("Green, 0 to 1"),
                                     "b": num("Blue, 0 to 1"), "a": num("Alpha, 0 to 1")})


def indices():
    return array(integer(minimum=0), "Indices into `points` and `colors` (empty: all in order)")


def primitive(name, d, props):
    return obj("foxglove." + name, d, props)


ARROW = primitive("ArrowPrimitive", "An arrow", {
    "pose": pose("Tail position and orientation; identity points along +x"),
    "shaft_length": num("Shaft length"), "shaft_diameter": num("Shaft diameter"),
    "head_length": num("Head length"), "head_diameter": num("Head diameter"),
    "color": color("Colour of the arrow")})
CUBE = primitive("CubePrimitive", "A box", {
    "pose": pose("Centre and orientation of the box"), "size": vector3("Edge lengths"),
    "color": color("Colour of the box")})
SPHERE = primitive("SpherePrimitive", "A sphere or ellipsoid", {
    "pose": pose("Centre and orientation"), "size": vector3("Diameters along each axis"),
    "color": color("Colour of the sphere")})
CYLINDER = primitive("CylinderPrimitive", "A cylinder, cone or truncated cone", {
    "pose": pose("Centre and orientation"), "size": vector3("Size of the bounding box"),
    "bottom_scale": num("Bottom face diameter as a share of the box (0 to 1)"),
    "top_scale": num("Top face diameter as a share of the box (0 to 1)"),
    "color": color("Colour of the cylinder")})
LINE_TYPE = enum_of_numbers("foxglove.LineType", "How the points are joined", [
    ("LINE_STRIP", 0, "Each point to the next"),
    ("LINE_LOOP", 1, "Each point to the next, and the last to the first"),
    ("LINE_LIST", 2, "Pairs of points: 0-1, 2-3, ...")])
LINE = primitive("LinePrimitive", "Points joined by lines", {
    "type": LINE_TYPE, "pose": pose("Origin of the points"), "thickness": num("Line thickness"),
    "scale_invariant": boolean("Thickness in screen pixels (true) or world units (false)"),
    "points": array(point3(), "The points"),
    "color": color("Colour of the whole line, unless `colors` is given"),
    "colors": array(color("A colour"), "Per-point colours (empty, or one per point)"),
    "indices": indices()})
TRIANGLES = primitive("TriangleListPrimitive", "Triangles, or a surface tiled by them", {
    "pose": pose("Origin of the triangles"),
    "points": array(point3(), "Vertices, three per triangle"),
    "color": color("Colour of the whole shape, unless `colors` is given"),
    "colors": array(color("A colour"), "Per-vertex colours (empty, or one per point)"),
    "indices": indices()})
TEXT = primitive("TextPrimitive", "A text label", {
    "pose": pose("Position and orientation of the text"),
    "billboard": boolean("Always face the camera (true) or follow the pose (false)"),
    "font_size": num("Height of one line of text"),
    "scale_invariant": boolean("Font size in screen pixels (true) or world units (false)"),
    "color": color("Colour of the text"), "text": string("The text")})
MODEL = primitive("ModelPrimitive", "A 3D model from a URL or embedded data", {
    "pose": pose("Origin of the model"), "scale": vector3("Scale along each axis"),
    "color": color("Colour used when `override_color` is true"),
    "override_color": boolean("Use `color` instead of the model's own materials"),
    "url": string("Where the model file is (or empty, with `data`)"),
    "media_type": string("Media type of `data`, e.g. model/gltf-binary"),
    "data": string("The embedded model", contentEncoding="base64")})

KEY_VALUE = obj("foxglove.KeyValuePair", "A key and its value",
                {"key": string("Key"), "value": string("Value")})

SCENE_ENTITY = obj("foxglove.SceneEntity", "One visual element of a 3D scene, in one frame", {
    "timestamp": time("When the entity is valid"),
    "frame_id": string("Frame of reference"),
    "id": string("Identifier; replaces an earlier entity of the same id on the topic"),
    "lifetime": duration("How long after `timestamp` it disappears (zero: until replaced)"),
    "frame_locked": boolean("Follow `frame_id` as it moves (true) or stay put (false)"),
    "metadata": array(KEY_VALUE, "Extra key-value pairs, keys unique"),
    "arrows": array(ARROW, "Arrows"), "cubes": array(CUBE, "Boxes"),
    "spheres": array(SPHERE, "Spheres"), "cylinders": array(CYLINDER, "Cylinders"),
    "lines": array(LINE, "Lines"), "triangles": array(TRIANGLES, "Triangle lists"),
    "texts": array(TEXT, "Texts"), "models": array(MODEL, "Models")})

DELETION = obj("foxglove.SceneEntityDeletion", "Removes entities published before", {
    "timestamp": time("Only entities older than this are removed"),
    "type": enum_of_numbers("foxglove.SceneEntityDeletionType", "What to remove", [
        ("MATCHING_ID", 0, "The entity of this topic with `id`"),
        ("ALL", 1, "Every entity of this topic")]),
    "id": string("The id to remove, for MATCHING_ID")})

NUMERIC_TYPE = enum_of_numbers("foxglove.NumericType", "Type of a packed field (little-endian)", [
    ("UNKNOWN", 0, "Unknown"), ("UINT8", 1, "Unsigned 8-bit integer"),
    ("INT8", 2, "Signed 8-bit integer"), ("UINT16", 3, "Unsigned 16-bit integer"),
    ("INT16", 4, "Signed 16-bit integer"), ("UINT32", 5, "Unsigned 32-bit integer"),
    ("INT32", 6, "Signed 32-bit integer"), ("FLOAT32", 7, "32-bit float"),
    ("FLOAT64", 8, "64-bit float")])

LOG_LEVEL = enum_of_numbers("foxglove.LogLevel", "Severity", [
    ("UNKNOWN", 0, "Unknown"), ("DEBUG", 1, "Debug"), ("INFO", 2, "Information"),
    ("WARNING", 3, "Warning"), ("ERROR", 4, "Error"), ("FATAL", 5, "Fatal")])


def foxglove(name, d, props, required=None):
    s = obj("foxglove." + name, d, props, required)
    s["$comment"] = "Foxglove's well-known schema in JSON encoding, written out in full (schemas/make.py)"
    return s


FOXGLOVE = {
    "foxglove.Grid": foxglove("Grid", "A 2D grid of data", {
        "timestamp": time("When the grid was made"),
        "frame_id": string("Frame of reference"),
        "pose": pose("The grid's corner in its frame; the grid lies in the x-y plane of the pose"),
        "column_count": integer("Columns in the grid", minimum=0),
        "cell_size": vector2("Cell size along x and y"),
        "row_stride": integer("Bytes from one row to the next in `data`", minimum=0),
        "cell_stride": integer("Bytes from one cell to the next in a row", minimum=0),
        "fields": array(obj("foxglove.PackedElementField", "A field of each packed cell", {
            "name": string("Field name"),
            "offset": integer("Byte offset within a cell", minimum=0),
            "type": NUMERIC_TYPE}), "The fields of a cell"),
        "data": string("The cells, row-major (rows along y)", contentEncoding="base64")}),
    "foxglove.SceneUpdate": foxglove("SceneUpdate", "Changes to the entities of a 3D scene", {
        "deletions": array(DELETION, "Entities to remove (applied first)"),
        "entities": array(SCENE_ENTITY, "Entities to add or replace")}),
    "foxglove.FrameTransform": foxglove("FrameTransform", "Where a child frame sits in its parent", {
        "timestamp": time("When the transform holds"),
        "parent_frame_id": string("The parent frame"),
        "child_frame_id": string("The child frame"),
        "translation": vector3("The child's origin in the parent frame"),
        "rotation": quaternion("The child's orientation in the parent frame")}),
    "foxglove.Log": foxglove("Log", "A log message", {
        "timestamp": time("When it was logged"), "level": LOG_LEVEL,
        "message": string("The message"), "name": string("Who logged it"),
        "file": string("Source file"), "line": integer("Source line", minimum=0)}),
}

def main():
    check = "--check" in sys.argv[1:]
    stale = []
    for name, schema in FOXGLOVE.items():
        path = HERE / (name + ".json")
        text = json.dumps(schema, indent=1) + "\n"
        if check:
            if not path.exists() or path.read_text() != text:
                stale.append(path.name)
        else:
            path.write_text(text)
    if stale:
        sys.exit("out of date (run python3 schemas/make.py): " + ", ".join(stale))


if __name__ == "__main__":
    main()
