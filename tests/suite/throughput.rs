//! What the fast paths may and may not change: leaving the advection term
//! out of a creeping flow keeps the end state, and the O(M²) topology is
//! evaluated at the geometry cadence only.

use ibrod::record::memory::MemoryRecorder;
use ibrod::record::schema::Quantity;
use ibrod::record::Recorder;
use ibrod::run::{simulation, RunOptions};
use ibrod::scene::{Scene, ValidScene};
use ibrod::simulation::RunSummary;

fn scene(preset: &str, sets: &[&str]) -> ValidScene {
    let mut s = Scene::load(preset).expect("preset");
    for set in sets {
        s.set(set).expect("override");
    }
    s.validate().expect("valid scene")
}

fn run(scene: &ValidScene, until: f64, steps: Option<u64>) -> (RunSummary, MemoryRecorder) {
    let opts = RunOptions {
        until: Some(until),
        steps,
        ..RunOptions::default()
    };
    let mut sim = simulation(scene, &opts).expect("simulation");
    let mut mem = MemoryRecorder::default();
    let summary = {
        let mut recs: [&mut dyn Recorder; 1] = [&mut mem];
        sim.run(&scene.run_facts(), &mut recs, None).expect("run")
    };
    (summary, mem)
}

#[test]
fn without_advection_a_creeping_ring_ends_in_the_same_state() {
    // μ = 10 on 16³: the run's Reynolds number is about 3e-4.
    let sets = [
        "fluid.grid=16",
        "kernel.width=\"1h\"",
        "fluid.viscosity=10",
        "time.step=\"auto\"",
    ];
    let on = scene("ring", &[&sets[..], &["fluid.advection=on"]].concat());
    let off = scene("ring", &[&sets[..], &["fluid.advection=off"]].concat());
    assert!(on.model.fluid.advection && !off.model.fluid.advection);
    let (a, _) = run(&on, 1500.0, None);
    let (b, _) = run(&off, 1500.0, None);
    assert!(a.reynolds < 1e-2, "Re = {}", a.reynolds);
    assert_eq!(a.shape, b.shape);
    assert_eq!(a.contacts.len(), b.contacts.len());
    let (ha, hb) = (a.helix.expect("ring fit"), b.helix.expect("ring fit"));
    assert!(
        (ha.radius - hb.radius).abs() < 1e-4 * ha.radius,
        "radius {} vs {}",
        ha.radius,
        hb.radius
    );
    assert!((ha.rise_per_radian.abs() - hb.rise_per_radian.abs()).abs() < 1e-4 * ha.radius);
    let e = a.energies.elastic.total();
    assert!((e - b.energies.elastic.total()).abs() < 1e-4 * e);
    // Not trivially equal: the advection term did something.
    assert_ne!(a.energies.kinetic, b.energies.kinetic);
}

#[test]
fn the_topology_is_evaluated_at_the_geometry_cadence_only() {
    let s = scene(
        "loop",
        &["fluid.grid=16", "kernel.width=\"1h\"", "record.every=10"],
    );
    let (summary, mem) = run(&s, 1.0, Some(26));
    let last = summary.steps;
    assert_eq!(last, 26);
    let with: Vec<u64> = mem
        .scalars
        .iter()
        .filter(|r| r.get(Quantity::Writhe).is_some())
        .map(|r| r.step)
        .collect();
    assert_eq!(with, [0, 10, 20, 26], "steps with a writhe");
    assert!(mem
        .scalars
        .iter()
        .all(|r| r.get(Quantity::Writhe).is_some() == r.get(Quantity::ContactSites).is_some()));
    let extreme = mem
        .scalars
        .iter()
        .filter_map(|r| r.get(Quantity::Writhe))
        .fold(0.0f64, |e, w| if w.abs() > e.abs() { w } else { e });
    assert_eq!(summary.extreme_writhe, Some(extreme));
}
