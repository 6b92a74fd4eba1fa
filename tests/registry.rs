//! The registry itself: every built-in plugin is registered under its kind (the linker can drop
//! an unused crate's registrations), every one has an example here, and every example and every
//! bundled scenario survives a RON round-trip.

use tela::core::registry::{entries, PluginKind};
use tela::core::scenario::{fragment_to_ron, parse, parse_fragment};

/// One example per plugin: (kind key, RON text).
const EXAMPLES: &[(&str, &str)] = &[
    (
        "topology",
        r#"Explicit(filaments: [(name: "a", from: (0, 0, 0), to: (1, 0, 0), elements: 4, radius: 0.1, bundle: 3, d1: (0, 0, 1))])"#,
    ),
    ("material", "StVenantKirchhoff(young: 276000, poisson: 0.3)"),
    ("beam", "EnhancedDirectorBeam(poisson_correction: false)"),
    ("beam", "SimoReissnerRod(shear_factor: 0.886)"),
    (
        "conditions",
        r#"Clamp(name: "c", node: (filament: "a", at: Start))"#,
    ),
    (
        "conditions",
        r#"Displacement(node: (filament: "a", at: Node(2)), of: Director2, x: 0.1, stage: "load")"#,
    ),
    (
        "conditions",
        r#"Rotation(node: (filament: "a", at: End), axis: (1, 0, 0), angle: 3.14, free_position: true)"#,
    ),
    (
        "conditions",
        r#"Force(node: (filament: "a", at: End), force: (0, 0, -1))"#,
    ),
    (
        "conditions",
        r#"Moment(node: (filament: "a", at: End), moment: (0, 1, 0))"#,
    ),
    (
        "load",
        r#"Ramp(increments: 20, min_increment: 1e-5, max_increment: 0.1, name: "bend")"#,
    ),
    ("linear", "Auto"),
    ("linear", "SparseLdlt(ordering: Natural)"),
    ("linear", "SparseLu()"),
    ("linear", "Krylov(method: Gmres, restart: 30, max_iterations: 500)"),
    ("outputs", r#"ParaView(every: 5, name: "fibres")"#),
    ("outputs", "FabricReport"),
    ("outputs", "CrossSections(at: [0.25, 0.5], axis: Y, every: 5, width: 600)"),
    ("outputs", "YarnEnvelopes(roller: 10, stations: 12, points: 40, every: 5)"),
    (
        "probes",
        r#"NodePosition(node: (filament: "a", at: End), label: "tip")"#,
    ),
    (
        "probes",
        r#"NodeDisplacement(node: (filament: "a", at: End))"#,
    ),
    ("probes", r#"NodeRotation(node: (filament: "a", at: End))"#),
    ("probes", r#"Reaction(condition: "c")"#),
    ("probes", "Energy"),
    ("probes", r#"ToolReaction(tool: "floor", area: 4.0)"#),
    ("probes", "ContactForces"),
    ("conditions", "HierarchicalHolding(tension: 0.02, column: [Periodic(level: Yarn, directions: [Normal])])"),
    ("conditions", r#"YarnTwist(name: "twist", turns_per_length: 0.2, stage: "twist")"#),
    ("conditions", r#"RigidBodies(levels: [Yarn, Column], twist: (turns_per_length: 0.2, stage: "twist"))"#),
    ("conditions", r#"Averaged(name: "sections", level: Yarn, ends: Start, directions: [Transverse, Normal], rotation: true, each: false, penalty: 2.0)"#),
    ("conditions", r#"CrossingShrinkage(name: "close up", level: Layer, penalty: 100.0)"#),
    ("conditions", r#"Periodic(level: Filament, directions: [Longitudinal], directors: true)"#),
    ("conditions", r#"BodyConditions(name: "tension", level: Yarn, ends: End, fixed: [Transverse], force: (0, 0, 0.01), stage: "separation")"#),
    ("conditions", r#"DistributedLoad(filament: "a", load: (0, 0, -1))"#),
    ("load", r#"Sequence(stages: [(name: "tension", increments: 5), (name: "slide", increments: 20, max_increment: 0.1)])"#),
    ("law", "PenaltyCoulomb(penalty: Relative(10.0), regularisation: 0.02, friction: 0.2, slip_length: 0.01)"),
    ("law", "LinearPenalty(penalty: Absolute(1e5))"),
    ("normal", "Standard"),
    ("normal", "WeaveDriven"),
    ("normal", "WeaveDrivenOverlap"),
    ("gap", "Gradual(max_reduction: 0.01)"),
    ("gap", "Gradual(max_reduction: 0.01, ratchet: true)"),
    ("topology", "AngleInterlock(weft_columns: 4, warp_columns: 2, filaments_per_yarn: 7)"),
    ("topology", "AngleInterlock(weft_columns: 2, warp_columns: 4, filaments_per_yarn: 1, binder: Orthogonal(layers: 3))"),
    ("topology", "AngleInterlock(weft_columns: 2, warp_columns: 2, binder: LayerToLayer(layers: 4))"),
    ("topology", r#"Weave2D(pattern: ["1100", "0110", "0011", "1001"], repeats: (2, 1), spacing: 2.0, filaments_per_yarn: 7, filament_radius: 0.1, bundle: 1920, element_length: 0.2)"#),
    ("topology", "BiaxialBraid(braid_angle: 30, pattern: Hercules, repeats: 2, spacing: 2.0, filaments_per_yarn: 7, filament_radius: 0.1, bundle: 1920, element_length: 0.2)"),
    ("load", "InitialConfiguration(twist_steps: 5, separation_steps: 20, relaxation_steps: 3)"),
    ("load", "TransverseCompression(final_thickness: 0.6, increments: 10, moving: Top, area: 4.0)"),
    ("load", r#"Forming(tools: [(name: "punch", tool: Composite(parts: [RigidCylinder(point: (-1, -5, 0.5), axis: (0, 1, 0), radius: 0.5), RigidCylinder(point: (1, -5, 0.5), axis: (0, 1, 0), radius: 0.5)]), place: Top, path: [(0, 0, -0.3), (0.5, 0, -0.3)]), (name: "die", tool: RigidPlane(point: (0, 0, 0), normal: (0, 0, 1)), place: Bottom)], stages: [(name: "press", increments: 10), (name: "slide", increments: 5, max_increment: 0.5)])"#),
    ("topology", "PlainWeave(warp: 2, weft: 3, spacing: 2.0, filaments_per_yarn: 7, filament_radius: 0.1, bundle: 1920, element_length: 0.2)"),
    ("gap", "NoReduction"),
    ("tools", r#"RigidPlane(name: "floor", point: (0, 0, 0), normal: (0, 0, 1), translation: (0, 0, 1), stage: "press")"#),
    ("tools", r#"RigidCylinder(name: "drum", point: (0, 0, 0), axis: (0, 1, 0), radius: 5, length: 10, inside: true)"#),
    ("tools", r#"PathTool(name: "punch", tool: RigidCylinder(point: (0, -5, 1), axis: (0, 1, 0), radius: 1), origin: (2.5, 2.5, 1.0), path: [("press", (0, 0, -0.3)), ("slide", (0.5, 0, -0.3))])"#),
    ("tools", r#"RigidCylinderSector(name: "nose", point: (0, -5, 0.5), axis: (0, 1, 0), radius: 0.5, from: (1, 0, 0), degrees: 180, length: 10, inside: false)"#),
    ("tools", r#"RigidRectangle(name: "face", point: (0, 0, 1), normal: (0, 0, -1), u: (1, 0, 0), u_min: -1, u_max: 1, v_min: -5, v_max: 5, translation: (0, 0, -0.5), stage: "press")"#),
    ("tools", r#"Composite(name: "punch", parts: [RigidPlane(point: (0, 0, 1), normal: (0, 0, -1)), RigidCylinder(point: (0, 0, 0), axis: (1, 0, 0), radius: 1)], translation: (0, 0, -1))"#),
];

fn name_of(example: &str) -> &str {
    example
        .split(|c: char| !c.is_alphanumeric() && c != '_')
        .next()
        .unwrap()
}

fn round_trip<T: ?Sized + PluginKind>(text: &str)
where
    Box<T>: serde::de::DeserializeOwned + serde::Serialize,
{
    let a: Box<T> = parse_fragment(text).unwrap_or_else(|e| panic!("{text}: {e}"));
    let ra = fragment_to_ron(&a);
    let b: Box<T> = parse_fragment(&ra).unwrap_or_else(|e| panic!("re-reading {ra}: {e}"));
    assert_eq!(ra, fragment_to_ron(&b), "round-trip of {text}");
}

fn names<T: ?Sized + PluginKind>() -> Vec<&'static str> {
    entries::<T>().iter().map(|e| e.name).collect()
}

#[test]
fn every_plugin_is_registered_and_has_a_round_tripping_example() {
    use tela::core::*;
    let built_in = tela::init();
    let kinds: Vec<(&str, Vec<&str>)> = vec![
        ("topology", names::<dyn topology::Topology>()),
        ("material", names::<dyn material::Material>()),
        ("beam", names::<dyn beam::BeamModel>()),
        ("conditions", names::<dyn bc::BoundaryCondition>()),
        ("load", names::<dyn load::LoadCase>()),
        ("linear", names::<dyn linear::LinearSolver>()),
        ("outputs", names::<dyn output::Output>()),
        ("probes", names::<dyn probe::Probe>()),
        ("law", names::<dyn contact::ContactLaw>()),
        ("normal", names::<dyn contact::NormalDirectionPolicy>()),
        ("gap", names::<dyn contact::GapReduction>()),
        ("tools", names::<dyn contact::RigidTool>()),
    ];
    let registered: Vec<&str> = kinds.iter().flat_map(|k| k.1.iter().copied()).collect();
    for n in built_in
        .iter()
        .chain(&["Auto", "SparseLdlt", "SparseLu", "Krylov", "ParaView"])
    {
        assert!(
            registered.contains(n),
            "{n} is not registered (linker dropped it?)"
        );
    }
    for (key, list) in &kinds {
        // `runtime_registration_extends_the_scenario_language` registers `RuntimeSvk` in this
        // process, maybe while this test runs (it used to fail here then, at random).
        for n in list.iter().filter(|n| **n != "RuntimeSvk") {
            assert!(
                EXAMPLES.iter().any(|(k, e)| k == key && name_of(e) == *n),
                "plugin {n} ({key}) has no example in tests/registry.rs"
            );
        }
    }
    for (key, text) in EXAMPLES {
        match *key {
            "topology" => round_trip::<dyn topology::Topology>(text),
            "material" => round_trip::<dyn material::Material>(text),
            "beam" => round_trip::<dyn beam::BeamModel>(text),
            "conditions" => round_trip::<dyn bc::BoundaryCondition>(text),
            "load" => round_trip::<dyn load::LoadCase>(text),
            "linear" => round_trip::<dyn linear::LinearSolver>(text),
            "outputs" => round_trip::<dyn output::Output>(text),
            "probes" => round_trip::<dyn probe::Probe>(text),
            "law" => round_trip::<dyn contact::ContactLaw>(text),
            "normal" => round_trip::<dyn contact::NormalDirectionPolicy>(text),
            "gap" => round_trip::<dyn contact::GapReduction>(text),
            "tools" => round_trip::<dyn contact::RigidTool>(text),
            k => panic!("unknown kind {k}"),
        }
    }
}

#[test]
fn bundled_scenarios_round_trip() {
    tela::init();
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut files = vec![root.join("quickstart.ron")];
    for dir in ["verification", "paper", "weaves"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            files.push(e.unwrap().path());
        }
    }
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let a = parse(&text, &f).unwrap_or_else(|e| panic!("{e}"));
        let ra = a.to_ron();
        let b = parse(&ra, &f).unwrap_or_else(|e| panic!("{}: re-reading: {e}\n{ra}", f.display()));
        assert_eq!(ra, b.to_ron(), "{}", f.display());
    }
}

#[test]
fn plugin_listing_documents_every_parameter() {
    for l in tela::all_plugins() {
        assert!(!l.summary.is_empty(), "{} has no description", l.name);
        for p in &l.params {
            assert!(
                !p.doc.is_empty(),
                "{}.{} has no doc comment",
                l.name,
                p.name
            );
        }
    }
    let md = tela::plugins_markdown();
    assert!(md.contains("### `EnhancedDirectorBeam`") && md.contains("poisson_correction"));
}

#[test]
fn runtime_registration_extends_the_scenario_language() {
    // The door for plugins from shared libraries: an entry registered at run time is read by
    // the same scenario syntax as the built-in ones.
    use tela::core::registry::{register_dynamic, Entry};
    tela::init();
    let entry = Entry::<dyn tela::core::material::Material> {
        name: "RuntimeSvk",
        summary: || "a run-time registered copy of StVenantKirchhoff",
        params: Vec::new,
        unit: false,
        deserialize: |d| {
            let m: tela::plugins::material::StVenantKirchhoff =
                tela::core::erased_serde::deserialize(d)?;
            Ok(Box::new(m))
        },
    };
    // The list of names is cached once made; a registration must replace it (the names of
    // "unknown material, known: …" and of `tela plugins`).
    let before = tela::core::registry::names::<dyn tela::core::material::Material>();
    assert!(!before.contains(&"RuntimeSvk"));
    register_dynamic(entry).unwrap();
    let after = tela::core::registry::names::<dyn tela::core::material::Material>();
    assert!(after.contains(&"RuntimeSvk") && after.len() == before.len() + 1);
    assert!(
        std::ptr::eq(
            after,
            tela::core::registry::names::<dyn tela::core::material::Material>()
        ),
        "an unchanged registry reuses its list"
    );
    let m: Box<dyn tela::core::material::Material> =
        parse_fragment("RuntimeSvk(young: 10, poisson: 0.25)").unwrap();
    assert!((m.axial_modulus() - 10.0).abs() < 1e-12);
    let err =
        parse_fragment::<Box<dyn tela::core::material::Material>>("Nope(young: 1)").unwrap_err();
    assert!(err.to_string().contains("RuntimeSvk"), "{err}");
    assert!(
        register_dynamic(entry).is_err(),
        "duplicate names are refused"
    );
}
