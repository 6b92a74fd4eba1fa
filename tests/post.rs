//! Pictures of a finished run (issue 12, item 5): the cross-sections a run writes at its end
//! and `tela post DIR [--at STEP] [--cut …]`, which draws them again at any step the run kept
//! and any cut, from the run's directory alone. The pictures hold what they claim: one filled
//! polygon per filament crossing the cut, one black contour per yarn envelope, one stroke per
//! filament running in the cut's plane, the scale bar's label in the scenario's unit; a cut
//! along a warp column shows its yarns wrapping round the weft columns. A step the run did not
//! keep and a missing directory are refused with what to do.

mod common;
use common::*;
use std::path::Path;
use tela::core::model::Model;
use tela::core::run::RunOptions;
use tela::plugins::post::picture::{cut, CutAxis, Plane};

/// Elements `<tag` in an SVG text.
fn count(svg: &str, tag: &str) -> usize {
    svg.matches(&format!("<{tag} ")).count()
}

/// Strokes of the envelopes' colour (`picture::ENVELOPE`), and coloured ones (the filaments
/// along the plane; the axes are black).
fn polylines(svg: &str) -> (usize, usize) {
    let with = |c: &str| {
        svg.split("<polyline ")
            .skip(1)
            .filter(|p| {
                p.split("/>")
                    .next()
                    .unwrap()
                    .contains(&format!("stroke=\"{c}\""))
            })
            .count()
    };
    let (envelopes, axes) = (with("#141414"), with("#000000"));
    (envelopes, count(svg, "polyline") - envelopes - axes)
}

/// Filaments whose reference centreline runs from one side of the plane `axis` = c to the
/// other (the topology's straight yarns cross it once), and those lying in it.
fn crossing_and_lying(m: &Model, k: usize, c: f64) -> (usize, usize) {
    let (mut crossing, mut lying) = (0, 0);
    for f in &m.filaments {
        let a = m.position(&m.reference, f.first_node)[k] - c;
        let b = m.position(&m.reference, f.first_node + f.n_nodes - 1)[k] - c;
        if a * b < 0.0 {
            crossing += 1;
        } else if a.abs() < f.section.radius && b.abs() < f.section.radius {
            lying += 1;
        }
    }
    (crossing, lying)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn tela_post_redraws_a_kept_step_at_any_cut() {
    let dir = out_dir("post_quickstart");
    let r = tela::run_file(
        &root().join("scenarios/quickstart.ron"),
        &dir,
        &RunOptions::default(),
    )
    .unwrap();
    assert!(r.converged(), "{:?}", r.summary.message);
    let m = &r.model;
    let last = r.records.len();
    let radius = m.filaments[0].section.radius;

    // The run's own pictures of its last step: x = ½ crosses every warp filament.
    let plane = Plane::at_fraction(m, CutAxis::X, 0.5);
    let (crossing, _) = crossing_and_lying(m, 0, plane.position);
    assert!(crossing > 0);
    let svg = read(&dir.join(format!("sections/x0.500_{last:06}.svg")));
    assert_eq!(count(&svg, "polygon"), crossing, "one section per filament");
    let (envelopes, along) = polylines(&svg);
    let pic = cut(m, &r.q, plane, Some(15.0), None).unwrap();
    assert_eq!(pic.sections.len(), crossing);
    assert_eq!(envelopes, pic.envelopes.len());
    // One filament per yarn: each crossing yarn's envelope is one contour.
    assert_eq!(envelopes, crossing);
    assert_eq!(along, pic.paths.len());
    assert!(svg.contains("0.5 mm") || svg.contains("1 mm"), "scale bar");
    assert!(svg.contains("z [mm]") && svg.contains("y [mm]"), "axes");
    let png = std::fs::read(dir.join(format!("sections/x0.500_{last:06}.png"))).unwrap();
    assert_eq!(&png[1..4], b"PNG");

    // A ParaView frame holds the filaments' DOFs exactly: the last one is the final state.
    let frame = dir.join(format!("filaments/filaments_{last:06}.vtu"));
    let q = tela::plugins::post::redraw::frame_state(m, &frame, &vec![0.0; m.n_dofs()]).unwrap();
    let p = m.layout.per_node;
    assert_eq!(
        q[..m.n_filament_nodes() * p],
        r.q[..m.n_filament_nodes() * p],
        "the frame's positions and directors"
    );

    // A cut along the first warp column (y at a quarter of the extent), at step 30.
    let (code, out, err) = tela(&[
        "post",
        dir.to_str().unwrap(),
        "--at",
        "30",
        "--cut",
        "y=0.25",
    ]);
    assert_eq!(code, 0, "{err}");
    let svg_path = dir.join("post/y0.250_000030.svg");
    assert!(out.contains(svg_path.to_str().unwrap()), "{out}");
    assert!(dir.join("post/y0.250_000030.png").is_file());
    let svg = read(&svg_path);
    let plane = Plane::at_fraction(m, CutAxis::Y, 0.25);
    let (crossing, lying) = crossing_and_lying(m, 1, plane.position);
    assert!(
        crossing > 0 && lying > 0,
        "{crossing} crossing, {lying} lying"
    );
    assert_eq!(
        count(&svg, "polygon"),
        crossing,
        "one section per weft filament"
    );
    let (envelopes, along) = polylines(&svg);
    assert_eq!(envelopes, crossing, "one envelope per weft yarn");
    assert!(along >= lying, "{along} strokes for {lying} warp filaments");
    assert!(svg.contains("step 30 (") && svg.contains("y = 1.2500 mm"));

    // The same cut of the last state: the warp yarns run the cell's length and wrap round
    // the weft columns (each rises and falls by more than a diameter).
    let pic = cut(m, &r.q, plane, Some(15.0), None).unwrap();
    let lx = (0..m.n_filament_nodes())
        .map(|n| m.position(&m.reference, n).x)
        .fold(0.0, f64::max);
    let wrapping = pic
        .paths
        .iter()
        .filter(|p| {
            let (u0, u1) = p
                .points
                .iter()
                .fold((f64::MAX, f64::MIN), |a, q| (a.0.min(q.0), a.1.max(q.0)));
            let (v0, v1) = p
                .points
                .iter()
                .fold((f64::MAX, f64::MIN), |a, q| (a.0.min(q.1), a.1.max(q.1)));
            u1 - u0 > 0.9 * lx && v1 - v0 > 2.0 * radius
        })
        .count();
    assert!(wrapping >= 1, "no warp yarn wraps in the cut");

    // Default: the scenario's cuts at the last step, and a position in the scenario's unit.
    let (code, _, err) = tela(&["post", dir.to_str().unwrap(), "--cut", "x=2.5mm"]);
    assert_eq!(code, 0, "{err}");
    assert!(dir.join(format!("post/x@2.5000_{last:06}.svg")).is_file());
}

#[test]
fn tela_post_refuses_a_step_not_kept_and_a_missing_directory() {
    let dir = out_dir("post_refusals");
    let (code, _, err) = tela(&["post", dir.join("nowhere").to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("nowhere: no such directory"), "{err}");
    let r = tela::run_file(
        &root().join("scenarios/verification/cantilever_tip_force.ron"),
        &dir,
        &RunOptions::default(),
    )
    .unwrap();
    assert!(r.converged());
    let last = r.records.len();
    let (code, _, err) = tela(&["post", dir.to_str().unwrap(), "--at", "100000"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("--at 100000")
            && err.contains("did not keep step 100000")
            && err.contains(&format!("it ended at step {last}")),
        "{err}"
    );
    let (code, _, err) = tela(&["post", dir.to_str().unwrap(), "--cut", "z=0.5"]);
    assert_eq!(code, 1);
    assert!(err.contains("--cut 'z=0.5'"), "{err}");
    // Its last step draws (a run without yarns: its section, no envelope).
    let (code, _, err) = tela(&["post", dir.to_str().unwrap(), "--cut", "x=0.2"]);
    assert_eq!(code, 0, "{err}");
    let svg = read(&dir.join(format!("post/x0.200_{last:06}.svg")));
    assert_eq!(count(&svg, "polygon"), 1);
    assert_eq!(polylines(&svg).0, 0);
    assert!(!svg.contains("nothing crosses it"));
    // A cut beyond the filaments says so, where they are, on the picture and on stderr.
    let (code, _, err) = tela(&["post", dir.to_str().unwrap(), "--cut", "x=1000mm"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("the cut x = 1000.0000")
            && err.contains("nothing crosses it: the filaments span x = "),
        "{err}"
    );
    let svg = read(&dir.join(format!("post/x@1000.0000_{last:06}.svg")));
    assert_eq!(count(&svg, "polygon"), 0);
    assert!(
        svg.contains("nothing crosses it"),
        "the caption says why the cut is empty"
    );
    // A run that replaces it (`--overwrite`) takes the old run's pictures away with it.
    let (code, _, err) = tela(&[
        "run",
        root()
            .join("scenarios/verification/cantilever_tip_force.ron")
            .to_str()
            .unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--overwrite",
        "-q",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        !dir.join("post").exists(),
        "tela post's pictures of the old run kept"
    );
}
