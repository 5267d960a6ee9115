"""Mesh: primitives, inline polygons, OBJ files, subdivision and located YAML errors."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from ecs_anim import App, SceneError
from ecs_anim.components import mesh as meshes
from ecs_anim.components.mesh import Mesh


def load_mesh(tmp_path, mesh_yaml: str) -> Mesh:
    path = tmp_path / "scene.yaml"
    path.write_text(f"entities:\n  - name: thing\n    mesh: {mesh_yaml}\n")
    return App().load(path).component("thing", Mesh)


def face_normals(m: Mesh) -> np.ndarray:
    v = m.vertices.astype(np.float64)
    t = m.triangles.astype(np.int64)
    return np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])


def positions(m: Mesh) -> set:
    return {tuple(np.round(p, 6)) for p in m.vertices.tolist()}


def check_layout(m: Mesh) -> None:
    assert m.vertices.dtype == np.float32 and m.vertices.shape[1] == 3
    assert m.normals.dtype == np.float32 and m.normals.shape == m.vertices.shape
    assert m.triangles.dtype == np.uint32 and m.triangles.shape[1] == 3
    assert m.edges.dtype == np.uint32 and m.edges.shape[1] == 2
    assert m.triangles.max() < len(m.vertices)
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5, err_msg="normals must be unit")


# --- primitives -----------------------------------------------------------------------


def test_box_from_yaml_has_24_vertices_bounds_and_flat_outward_normals(tmp_path):
    m = load_mesh(tmp_path, "{primitive: box, size: [2, 4, 6]}")
    check_layout(m)
    assert len(m.vertices) == 24 and len(m.triangles) == 12
    np.testing.assert_allclose(m.vertices.min(axis=0), [-1, -2, -3])
    np.testing.assert_allclose(m.vertices.max(axis=0), [1, 2, 3])
    # each vertex's normal is the axis on which it sits at the extreme: flat, outward
    half = np.array([1, 2, 3])
    on_face = np.isclose(np.abs(m.vertices), half) & (np.abs(m.normals) > 0.5)
    assert on_face.sum(axis=1).tolist() == [1] * 24, "each normal is one axis, the face's own"
    assert np.all(np.sign(m.normals.sum(axis=1)) == np.sign((m.vertices * np.abs(m.normals)).sum(axis=1)))
    # counter-clockwise from outside: winding normal agrees with the stored normal
    corner_normal = m.normals[m.triangles[:, 0]]
    assert np.all(np.einsum("ij,ij->i", face_normals(m), corner_normal) > 0)
    # 6 quads of 4 edges each, no diagonals
    assert len(m.edges) == 24
    lengths = np.linalg.norm(m.vertices[m.edges[:, 0]] - m.vertices[m.edges[:, 1]], axis=1)
    assert set(np.round(lengths, 6)) == {2.0, 4.0, 6.0}, "edges are box edges, never face diagonals"


def test_box_default_size_is_unit_cube(tmp_path):
    m = load_mesh(tmp_path, "{primitive: box}")
    np.testing.assert_allclose(m.vertices.min(axis=0), [-0.5] * 3)
    np.testing.assert_allclose(m.vertices.max(axis=0), [0.5] * 3)


def test_sphere_normals_unit_radial_and_outward(tmp_path):
    m = load_mesh(tmp_path, "{primitive: sphere, radius: 2, segments: 12, rings: 6}")
    check_layout(m)
    assert len(m.vertices) == 2 + 5 * 12
    np.testing.assert_allclose(np.linalg.norm(m.vertices, axis=1), 2.0, rtol=1e-6)
    assert np.all(np.einsum("ij,ij->i", m.normals, m.vertices) > 0), "normals point out"
    np.testing.assert_allclose(m.normals, m.vertices / 2.0, atol=1e-6)
    fn = face_normals(m)
    centroids = m.vertices[m.triangles].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", fn, centroids) > 0), "triangles wind counter-clockwise from outside"
    # closed by index: every edge is shared by exactly two triangles
    t = m.triangles.astype(np.int64)
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert np.all(counts == 2)


def test_cylinder_caps_and_side(tmp_path):
    m = load_mesh(tmp_path, "{primitive: cylinder, radius: 0.5, height: 3, segments: 16}")
    check_layout(m)
    np.testing.assert_allclose(m.vertices[:, 1].min(), -1.5)
    np.testing.assert_allclose(m.vertices[:, 1].max(), 1.5)
    radial = np.linalg.norm(m.vertices[:, [0, 2]], axis=1)
    side = np.abs(m.normals[:, 1]) < 1e-6
    np.testing.assert_allclose(radial[side], 0.5, rtol=1e-6)
    np.testing.assert_allclose(m.normals[side][:, [0, 2]], m.vertices[side][:, [0, 2]] / 0.5, atol=1e-6)
    caps = ~side
    np.testing.assert_allclose(m.normals[caps][:, 1], np.sign(m.vertices[caps][:, 1]))
    fn = face_normals(m)
    assert np.all(np.einsum("ij,ij->i", fn, m.vertices[m.triangles].mean(axis=1)) > 0)
    assert len(m.triangles) == 16 * 2 + 16 * 2


def test_plane_faces_up_in_xz():
    m = meshes.plane((2, 4))
    check_layout(m)
    np.testing.assert_allclose(m.vertices[:, 1], 0)
    np.testing.assert_allclose(np.abs(m.vertices[:, [0, 2]]), np.tile([1, 2], (4, 1)))
    np.testing.assert_allclose(m.normals, np.tile([0, 1, 0], (4, 1)))
    fn = face_normals(m)
    assert np.all(fn[:, 1] > 0) and len(m.edges) == 4


# --- subdivision ----------------------------------------------------------------------

QUAD = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
TRI = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0]], dtype=float)


@pytest.mark.parametrize("levels", [0, 1, 2, 3, 4])
def test_subdivided_quad_counts(levels):
    m = meshes.subdivide(QUAD, [[0, 1, 2, 3]], levels)
    quads = 4 ** levels
    assert len(m.triangles) == 2 * quads
    assert len(m.vertices) == (2 ** levels + 1) ** 2
    side = 2 ** levels
    assert len(m.edges) == 2 * side * (side + 1), "grid edges, no diagonals"
    assert meshes.subdivided_vertex_count(4, np.zeros((0, 3)), np.array([[0, 1, 2, 3]]), levels) == len(m.vertices)


def test_subdivided_quad_is_a_regular_grid():
    m = meshes.subdivide(QUAD, [[0, 1, 2, 3]], 3)
    grid = {(x / 8, y / 8, 0.0) for x in range(9) for y in range(9)}
    assert positions(m) == grid


def test_triangle_level_one_has_edge_midpoints():
    m = meshes.subdivide(TRI, [[0, 1, 2]], 1)
    assert len(m.vertices) == 6 and len(m.triangles) == 4
    expected = {tuple(p) for p in TRI.tolist()}
    for a, b in ((0, 1), (1, 2), (2, 0)):
        expected.add(tuple(((TRI[a] + TRI[b]) / 2).tolist()))
    assert positions(m) == expected
    # 4 children of equal area, all facing +z like the parent
    fn = face_normals(m)
    np.testing.assert_allclose(fn[:, 2], 1.0)  # twice the area (2 * 0.5) each, pointing +z


def test_quad_level_one_adds_edge_midpoints_and_centre():
    m = meshes.subdivide(QUAD, [[0, 1, 2, 3]], 1)
    new = positions(m) - {tuple(p) for p in QUAD.tolist()}
    assert new == {(0.5, 0, 0), (1, 0.5, 0), (0.5, 1, 0), (0, 0.5, 0), (0.5, 0.5, 0)}


def test_shared_edges_share_vertices():
    # two triangles on the diagonal of a square, subdivided twice: no duplicate positions
    m = meshes.subdivide(QUAD, [[0, 1, 2], [0, 2, 3]], 2)
    assert len(positions(m)) == len(m.vertices), "a shared edge must not duplicate its midpoints"
    # independent count: a square cut by one diagonal, each half 4^2 sub-triangles -> grid (4+1)^2
    assert len(m.vertices) == 25
    # a mesh with a triangle next to a quad
    verts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0.5, 0]], dtype=float)
    m = meshes.subdivide(verts, [[0, 1, 2, 3], [1, 4, 2]], 2)
    assert len(positions(m)) == len(m.vertices)


def test_subdivided_box_is_watertight_by_position_on_a_grid(tmp_path):
    m = load_mesh(tmp_path, "{primitive: box, size: [1, 4, 1], subdivide: 3}")
    assert len(m.triangles) == 6 * 64 * 2
    # every vertex lies on the 1/8 grid of each face
    steps = m.vertices / np.array([1, 4, 1]) * 8
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-5)
    # flat normals kept
    assert np.all(np.isclose(np.abs(m.normals), 0) | np.isclose(np.abs(m.normals), 1))
    # watertight by position: each edge (as a pair of positions) is used by exactly two triangles
    _, position_id = np.unique(m.vertices, axis=0, return_inverse=True)
    t = position_id.reshape(-1)[m.triangles.astype(np.int64)]
    pairs = [np.sort(t[:, [a, b]], axis=1) for a, b in ((0, 1), (1, 2), (2, 0))]
    _, counts = np.unique(np.concatenate(pairs), axis=0, return_counts=True)
    assert np.all(counts == 2), "the subdivided box has cracks"
    # distinct positions: 6 faces of 9x9, minus shared edges and corners = 8*8*6 + 2 = 386
    assert len(positions(m)) == 6 * 8 * 8 + 2


def test_given_normals_are_interpolated_and_renormalised():
    normals = [[0, 0, 1], [1, 0, 0], [1, 0, 0], [0, 0, 1]]
    m = meshes.subdivide(QUAD, [[0, 1, 2, 3]], 1, normals=normals)
    index = {tuple(np.round(p, 6)): i for i, p in enumerate(m.vertices.tolist())}
    s = 1 / np.sqrt(2)
    np.testing.assert_allclose(m.normals[index[(0.5, 0, 0)]], [s, 0, s], atol=1e-6)
    np.testing.assert_allclose(m.normals[index[(0, 0.5, 0)]], [0, 0, 1], atol=1e-6)


def test_computed_normals_of_a_flat_quad_equal_the_plane_normal(tmp_path):
    # quad in the plane x + y + z = 1, listed counter-clockwise seen from +n
    m = load_mesh(tmp_path, "{vertices: [[1, 0, 0], [0, 1, 0], [-1, 1, 1], [0, 0, 1]], faces: [[0, 1, 2, 3]], subdivide: 2}")
    check_layout(m)
    np.testing.assert_allclose(m.normals, np.tile(np.ones(3) / np.sqrt(3), (len(m.normals), 1)), atol=1e-6)


def test_vertex_normals_are_area_weighted():
    # two triangles sharing vertex 0: a big one facing +z and a small one facing +x
    v = np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    tris = np.array([[0, 1, 2], [0, 3, 4]])
    n = meshes.vertex_normals(v, tris)
    expected = np.array([1.0 * 1, 0, 16.0])  # area ratio 8 : 0.5 -> weights 16 : 1
    np.testing.assert_allclose(n[0], expected / np.linalg.norm(expected), atol=1e-6)


def test_inline_mixed_faces_and_given_normals(tmp_path):
    m = load_mesh(tmp_path, textwrap.dedent("""\
        {vertices: [[0,0,0], [1,0,0], [1,1,0], [0,1,0], [2,0,0]],
              normals: [[0,0,2], [0,0,1], [0,0,1], [0,0,1], [0,0,1]],
              faces: [[0,1,2,3], [1,4,2]]}"""))
    check_layout(m)
    assert len(m.triangles) == 3 and len(m.edges) == 6
    np.testing.assert_allclose(m.normals[0], [0, 0, 1])


def test_obj_file_relative_to_scene_dir(tmp_path):
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "square.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    m = load_mesh(tmp_path, "{file: models/square.obj, subdivide: 1}")
    check_layout(m)
    assert len(m.triangles) == 8  # trimesh gives 2 triangles, each split in 4
    np.testing.assert_allclose(m.vertices.min(axis=0), [0, 0, 0])
    np.testing.assert_allclose(m.vertices.max(axis=0), [1, 1, 0])
    np.testing.assert_allclose(m.normals, np.tile([0, 0, 1], (len(m.normals), 1)), atol=1e-6)


# --- errors ---------------------------------------------------------------------------


ERRORS = [
    ("{vertices: [[0,0,0],[1,0,0],[0,1,0]], faces: [[0, 1, 7]]}", 3, ["face 0", "index 7", "3 vertices"]),
    ("{vertices: [[0,0,0],[1,0,0],[0,1,0]], faces: [[0, 1]]}", 3, ["3 or 4"]),
    ("{vertices: [[0,0,0],[1,0,0],[0,1,0],[1,1,0],[2,2,0]], faces: [[0, 1, 2, 3, 4]]}", 3, ["3 or 4"]),
    ("{vertices: [[0,0,0],[1,0,0],[0,1,0]], normals: [[0,0,1]], faces: [[0, 1, 2]]}", 3, ["1 normals for 3 vertices"]),
    ("{vertices: [[0,0,0],[1,0,0],[0,1,0]], normals: [[0,0,1],[0,0,0],[0,0,1]], faces: [[0, 1, 2]]}", 3, ["normal 1 has zero length"]),
    ("{vertices: [[0,0,0],[1,0,0],[0,1,0]]}", 3, ["faces is missing"]),
    ("{primitive: box, size: [1, -1, 1]}", 3, ["positive"]),
    ("{primitive: box, size: [1, 1]}", 3, ["3 numbers"]),
    ("{primitive: sphere, radius: 0}", 3, ["positive"]),
    ("{primitive: cylinder, height: -2}", 3, ["positive"]),
    ("{primitive: sphere, size: [1, 1, 1]}", 3, ["does not apply to primitive sphere", "radius"]),
    ("{primitive: teapot}", 3, ["box, sphere, cylinder, plane"]),
    ("{primitive: box, file: a.obj}", 3, ["exactly one of"]),
    ("{subdivide: 2}", 3, ["exactly one of"]),
    ("{primitive: box, subdivide: 7}", 3, ["at most 6"]),
    ("{primitive: sphere, segments: 4096, rings: 4096, subdivide: 4}", 3, ["would have", "vertices after subdivide: 4", "at most 20,000,000"]),
    ("{file: nowhere.obj}", 3, ["not found", "nowhere.obj"]),
    ("{file: broken.ply}", 3, ["cannot read", "broken.ply"]),
    ("{file: empty.obj}", 3, ["no triangles", "empty.obj"]),
]


@pytest.mark.parametrize("mesh_yaml, line, phrases", ERRORS)
def test_errors_are_located(tmp_path, mesh_yaml, line, phrases):
    (tmp_path / "broken.ply").write_text("this is not a ply file\n")
    (tmp_path / "empty.obj").write_text("# nothing here\n")
    path = tmp_path / "scene.yaml"
    path.write_text(f"seed: 1\nentities:\n  - name: thing\n    mesh: {mesh_yaml}\n")
    with pytest.raises(SceneError) as info:
        App().load(path)
    text = str(info.value)
    assert f"scene.yaml:{line + 1}:" in text, text
    assert "thing" in text and "mesh" in text, text
    for phrase in phrases:
        assert phrase in text, f"{phrase!r} missing from: {text}"


def test_face_index_error_points_at_the_face_row(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text(textwrap.dedent("""\
        entities:
          - name: thing
            mesh:
              vertices: [[0,0,0], [1,0,0], [0,1,0]]
              faces:
                - [0, 1, 2]
                - [0, 2, 5]
        """))
    with pytest.raises(SceneError) as info:
        App().load(path)
    assert "scene.yaml:7:" in str(info.value) and "face 1 uses vertex index 5" in str(info.value)


def test_plain_functions_reject_bad_input():
    with pytest.raises(ValueError, match="index 9"):
        meshes.subdivide(TRI, [[0, 1, 9]], 1)
    with pytest.raises(ValueError, match="2 normals for 3 vertices"):
        meshes.subdivide(TRI, [[0, 1, 2]], 0, normals=[[0, 0, 1], [0, 0, 1]])


@pytest.mark.parametrize("mesh_yaml", [
    "{primitive: box, subdivide: 2}", "{primitive: plane, subdivide: 2}",
    "{primitive: sphere, segments: 7, rings: 5, subdivide: 2}", "{primitive: cylinder, segments: 5, subdivide: 2}",
])
def test_vertex_cap_prediction_matches_real_subdivision(tmp_path, mesh_yaml):
    # the size check refuses a mesh before building it, so its count must be the real one
    m = load_mesh(tmp_path, mesh_yaml)
    kind = mesh_yaml.split()[1].rstrip(",}")
    coarse = load_mesh(tmp_path, mesh_yaml.replace("subdivide: 2", "subdivide: 0"))
    build, fields, counts = meshes.BUILT_IN_PRIMITIVES[kind]
    args = {key: schema.default for key, schema in fields.items()}
    if kind == "sphere":
        args.update(segments=7, rings=5)
    if kind == "cylinder":
        args["segments"] = 5
    v, e, t, q = counts(**args)
    assert (v, e) == (len(coarse.vertices), len(coarse.edges))
    assert 2 * q + t == len(coarse.triangles)
    assert meshes._predict_vertices(v, e, t, q, 2) == len(m.vertices)


def test_edges_after_subdivision_are_the_unique_polygon_edges():
    # independent check: edges collected face by face in a Python loop, duplicates removed
    verts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0.5, 0]], dtype=float)
    for levels in (1, 2):
        m = meshes.subdivide(verts, [[0, 1, 2, 3], [1, 4, 2]], levels)
        seen = set()
        for t in m.triangles.tolist():
            for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
                seen.add((min(a, b), max(a, b)))
        got = {tuple(e) for e in m.edges.tolist()}
        assert len(got) == len(m.edges), "edges are unique"
        assert all(a < b for a, b in got)
        # polygon edges are triangle edges minus one diagonal per quad
        quads = 4 ** levels
        assert got <= seen and len(seen) - len(got) == quads


@pytest.mark.parametrize("suffix", ["ply", "glb"])
def test_ply_and_glb_files_load(tmp_path, suffix):
    trimesh = pytest.importorskip("trimesh")
    corners = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    tetra = trimesh.Trimesh(vertices=corners, faces=[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], process=False)
    tetra.export(tmp_path / f"tetra.{suffix}")
    m = load_mesh(tmp_path, f"{{file: tetra.{suffix}, subdivide: 2}}")
    check_layout(m)
    assert len(m.triangles) == 4 * 16
    assert positions(m) >= {tuple(map(float, c)) for c in corners}
    centroid = np.full(3, 0.25)
    fn = face_normals(m)
    assert np.all(np.einsum("ij,ij->i", fn, m.vertices[m.triangles].mean(axis=1) - centroid) > 0), "winding kept"
