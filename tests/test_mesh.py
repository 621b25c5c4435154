"""SurfaceMesh and icosphere: sizes, orientation, geometric quantities, convergence, export."""

import meshio
import numpy as np
import pytest

import capsulekit as ck
from capsulekit.geometry.shapes import icosphere_nodes

EXACT = 1e-12


@pytest.mark.parametrize("level, nodes", [(2, 162), (3, 642), (4, 2562), (5, 10242)])
def test_icosphere_node_counts_match_the_paper_levels(level, nodes):
    mesh = ck.icosphere(level)
    assert mesh.n_points == nodes == icosphere_nodes(level)
    assert mesh.n_triangles == 2 * nodes - 4  # Euler: closed genus-0 triangulation
    assert ck.icosphere_level(nodes) == level


def test_icosphere_is_closed_outward_and_on_the_sphere():
    mesh = ck.icosphere(3, radius=2.5)
    assert mesh.is_closed()
    assert np.allclose(np.linalg.norm(mesh.points, axis=1), 2.5, rtol=EXACT)
    # outward: the normal of each triangle points away from the centre
    assert np.all(np.einsum("ij,ij->i", mesh.triangle_normals, mesh.triangle_centroids) > 0)
    assert mesh.volume > 0
    assert np.allclose(mesh.centroid, 0.0, atol=EXACT)
    assert mesh.vertex_areas.sum() == pytest.approx(mesh.area, rel=EXACT)
    assert np.allclose(np.linalg.norm(mesh.vertex_normals, axis=1), 1.0)


def test_volume_and_area_converge_at_second_order():
    levels = np.arange(1, 6)
    h = np.array([ck.icosphere(k).edge_lengths.mean() for k in levels])
    err_v = [abs(ck.icosphere(k).volume / (4 * np.pi / 3) - 1) for k in levels]
    err_a = [abs(ck.icosphere(k).area / (4 * np.pi) - 1) for k in levels]
    rate_v = np.polyfit(np.log(h), np.log(err_v), 1)[0]
    rate_a = np.polyfit(np.log(h), np.log(err_a), 1)[0]
    # inscribed flat triangles: chord error O(h²) for both (measured 2.0 and 2.0)
    assert rate_v == pytest.approx(2.0, abs=0.1)
    assert rate_a == pytest.approx(2.0, abs=0.1)


def _ellipsoid_level_error(points, axes):
    return float(np.abs(np.sqrt(((points / axes) ** 2).sum(axis=1)) - 1.0).max())


@pytest.mark.parametrize("level", [1, 2, 3])
def test_refined_keeps_the_icosphere_numbering_and_lifts_midpoints_onto_the_surface(level):
    """icosphere(k).refined() has icosphere(k + 1)'s connectivity and nodes (to the normal-lift error),
    and on a deformed (ellipsoidal) mesh its new nodes lie far closer to the surface than the chord
    midpoints (measured 17x, 7x, 7x at levels 1, 2, 3)."""
    coarse, fine = ck.icosphere(level, 2.0), ck.icosphere(level + 1, 2.0)
    refined = coarse.refined()
    assert np.array_equal(refined.triangles, fine.triangles)
    assert np.array_equal(refined.points[: coarse.n_points], coarse.points)
    assert np.abs(refined.points - fine.points).max() < 4e-3 * 2.0
    axes = np.array([2.6, 1.6, 2.0])
    ellipsoid = coarse.with_points(coarse.points * axes / 2.0)
    chord = 0.5 * (ellipsoid.points[ellipsoid.edges[:, 0]] + ellipsoid.points[ellipsoid.edges[:, 1]])
    lifted = ellipsoid.refined().points[coarse.n_points:]
    assert _ellipsoid_level_error(lifted, axes) < 0.2 * _ellipsoid_level_error(chord, axes)
    assert ellipsoid.refined().is_closed()


def test_centroid_and_volume_follow_a_translation_and_scaling():
    mesh = ck.icosphere(2)
    moved = mesh.translated([0.1, -0.2, 3.0]).scaled(2.0)
    assert np.allclose(moved.centroid, [0.2, -0.4, 6.0], atol=1e-12)
    assert moved.volume == pytest.approx(8 * mesh.volume, rel=EXACT)
    assert moved.flipped().volume == pytest.approx(-moved.volume, rel=EXACT)
    assert not moved.flipped().triangles is moved.triangles


def test_meshes_are_immutable_and_validated():
    mesh = ck.icosphere(1)
    with pytest.raises(ValueError):
        mesh.points[0, 0] = 1.0
    with pytest.raises(ck.MeshError, match=r"\(n, 3\)"):
        ck.SurfaceMesh(np.zeros((4, 2)), [[0, 1, 2]])
    with pytest.raises(ck.MeshError, match="out of range"):
        ck.SurfaceMesh(np.zeros((3, 3)), [[0, 1, 3]])
    with pytest.raises(ck.MeshError, match="NaN"):
        ck.SurfaceMesh(np.full((3, 3), np.nan), [[0, 1, 2]])
    with pytest.raises(ck.ParameterError, match="642"):
        ck.icosphere_level(1000)
    with pytest.raises(ck.ParameterError):
        ck.icosphere(-1)


def test_open_mesh_is_not_closed():
    mesh = ck.icosphere(2)
    opened = ck.SurfaceMesh(mesh.points, mesh.triangles[1:])
    assert not opened.is_closed()


def test_write_round_trips_through_meshio(tmp_path):
    mesh = ck.icosphere(2).with_labels(np.arange(320) % 3)
    tension = np.linspace(0, 1, mesh.n_triangles)
    path = mesh.write(tmp_path / "capsule.vtu", cell_data={"tension": tension})
    back = meshio.read(path)
    assert np.allclose(back.points, mesh.points)
    assert np.array_equal(back.cells_dict["triangle"], mesh.triangles)
    assert np.allclose(back.cell_data["tension"][0], tension)
    assert np.array_equal(back.cell_data["label"][0], mesh.labels)
    assert not list(tmp_path.glob(".*tmp*")), "the temporary file must be renamed away"


def edge_ratio(mesh):
    x = mesh.points[mesh.triangles]
    e = np.linalg.norm(x[:, [1, 2, 0]] - x, axis=2)
    return e.max() / e.min()


@pytest.mark.parametrize("frequency", [1, 3, 5, 6, 12, 16, 20])
def test_a_geodesic_sphere_is_a_closed_outward_mirror_symmetric_sphere_of_10f2_plus_2_nodes(frequency):
    from capsulekit.geometry.sections import mirror_plane
    from capsulekit.geometry.shapes import geodesic_sphere, sphere_frequency

    mesh = geodesic_sphere(frequency, radius=1.5)
    assert mesh.n_points == 10 * frequency**2 + 2 and sphere_frequency(mesh.n_points) == frequency
    assert mesh.is_closed() and mesh.n_triangles == 2 * mesh.n_points - 4
    assert np.allclose(np.linalg.norm(mesh.points, axis=1), 1.5, rtol=EXACT)
    assert np.all(np.einsum("ij,ij->i", mesh.triangle_normals, mesh.triangle_centroids) > 0)
    assert all(mirror_plane(mesh, axis) for axis in range(3))  # what the mirror-symmetric wall solve needs
    level = (frequency & -frequency).bit_length() - 1
    assert np.array_equal(mesh.points[: icosphere_nodes(level)], ck.icosphere(level, 1.5).points)  # its nodes first
    if level >= 2:  # cut from the level-2 icosphere or finer: its quality (1.19 at level 4; the icosahedron cut by 5: 1.32)
        assert edge_ratio(mesh) < 1.21


def test_the_geodesic_sphere_of_a_power_of_two_is_the_icosphere_and_refines_at_second_order():
    from capsulekit.geometry.shapes import geodesic_sphere, sphere_of_nodes

    assert np.array_equal(geodesic_sphere(16).triangles, ck.icosphere(4).triangles)
    assert np.array_equal(sphere_of_nodes(2562).points, ck.icosphere(4).points)
    defects = [1 - geodesic_sphere(f).volume / (4 * np.pi / 3) for f in (5, 10, 20, 40)]
    assert defects[-2] / defects[-1] == pytest.approx(4.0, rel=0.01)  # O(h²): the chords' volume defect
    assert 1 - sphere_of_nodes(2562).volume / (4 * np.pi / 3) > defects[2]  # 4002 nodes: finer than the paper's
    for bad in (4000, 0, 2562.0, 10 * 257**2 + 2):
        with pytest.raises(ck.ParameterError, match="10 f² \\+ 2"):
            sphere_of_nodes(bad)


def test_a_shape_carried_onto_a_finer_sphere_keeps_its_material_points_and_its_volume():
    """An ellipsoid x ↦ A x of the 2562-node sphere carried onto the 4002-node one: within the coarse
    facets' chord error of the exact map, its volume scaled by the rest meshes' ratio, still symmetric."""
    from capsulekit.geometry.sections import mirror_plane
    from capsulekit.geometry.shapes import sphere_of_nodes
    from capsulekit.geometry.transfer import carried_onto

    coarse, fine = sphere_of_nodes(2562, 0.9), sphere_of_nodes(4002, 0.9)
    stretch = np.array([0.8, 0.9, 1.3])
    carried = carried_onto(coarse, coarse.points * stretch, fine)
    chord = 0.9 * 1.3 * (np.linalg.norm(coarse.points[coarse.triangles[:, 1]] - coarse.points[coarse.triangles[:, 0]],
                                        axis=1).max() / 0.9) ** 2 / 8
    assert np.abs(carried - fine.points * stretch).max() < 1.5 * chord  # 8.1e-4 against a chord sag of 7.0e-4
    assert fine.with_points(carried).volume == pytest.approx(
        coarse.with_points(coarse.points * stretch).volume * fine.volume / coarse.volume, rel=1e-12)
    assert all(mirror_plane(fine.with_points(carried), axis) for axis in range(3))
    assert np.allclose(carried_onto(coarse, coarse.points * stretch, coarse), coarse.points * stretch, atol=1e-12)
    with pytest.raises(ck.MeshError, match="2562"):
        carried_onto(coarse, fine.points, fine)


def test_a_geodesic_charts_refined_shape_starts_a_run_on_the_finer_sphere():
    """4n − 6 nodes after 1002 (f 10) is 4002 (f 20), but the subdivided 1002-node mesh is not the 4002-node
    sphere (its cuts come after the halvings): the shape is carried onto the finer sphere instead, and on
    an icosphere it is still the subdivision."""
    from capsulekit.charts import ChartSpec

    for nodes, carried in ((1002, True), (162, False)):
        spec = ChartSpec(law="nh", size_ratios=(0.9,), capillary_numbers=(0.05,), geometry="square", nodes=nodes)
        rest = spec.simulation(0.9, 0.05).reference_mesh()
        shape = rest.points * np.array([0.9, 0.9, 1.2])
        finer = spec.refined().simulation(0.9, 0.05)
        start = finer.reference_mesh().with_points(spec.refined_shape(shape))
        assert start.n_points == 4 * nodes - 6
        finer._checked_start(start)  # the finer run's connectivity
        subdivided = ck.SurfaceMesh(shape, rest.triangles).refined()
        assert np.array_equal(start.points, subdivided.points) != carried
        assert start.volume == pytest.approx(subdivided.volume, rel=2e-3)
