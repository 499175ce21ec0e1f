//! End-to-end tests of `sort-paths`, and a property test of its exactness against the obvious
//! O(n²) scan written out here independently.

use crate::common;

use muralist::doc::{self, Cap, Color, Document, Path, Point, Role, Spray};
use muralist::geom::dist;
use muralist::plan::sort::{self, Objective, Options, Side};
use proptest::prelude::*;

const EXE: &str = env!("CARGO_BIN_EXE_sort-paths");

fn line(id: &str, pts: &[Point]) -> Path {
    Path::new(id, Role::Stroke, Color::BLACK, Cap::Thin, 0.01, pts.to_vec())
}

fn closed(id: &str, pts: &[Point]) -> Path {
    let mut v = pts.to_vec();
    v.push(pts[0]);
    let mut p = line(id, &v);
    p.closed = true;
    p
}

/// A document of these paths, its coordinates on the 0.1 mm grid the tools write (so that the
/// tool's output compares exactly with it).
fn doc_of(paths: Vec<Path>) -> Document {
    let mut d = Document {
        paths,
        ..Document::default()
    };
    d.round_coordinates();
    d
}

fn json(d: &Document) -> Vec<u8> {
    doc::write_string(d).into_bytes()
}

/// The naive greedy: every remaining candidate scanned at every step. Heights per `side`; the first
/// path too is the one of least rank from the anchor (distance plus height terms); ties by path
/// index, then candidate
/// (first point, last point; a loop's vertices in order). Returns (id, first point) in order.
fn naive(paths: &[Path], w: f64, side: Side) -> Vec<(String, Point)> {
    let b = doc::bounds_of(paths.iter().flat_map(|p| p.points.iter())).expect("some points");
    let corner_dir = |c: Point, o: Point| (c, muralist::geom::direction(c, o).expect("a real box"));
    let diag = match side {
        Side::TopRight => Some(corner_dir([b[2], b[3]], [b[0], b[1]])),
        Side::BottomLeft => Some(corner_dir([b[0], b[1]], [b[2], b[3]])),
        _ => None,
    };
    let h = |p: Point| match side {
        Side::Bottom => p[1] - b[1],
        Side::Top => b[3] - p[1],
        Side::Left => p[0] - b[0],
        Side::Right => b[2] - p[0],
        _ => {
            let (c, d) = diag.expect("a diagonal side");
            (p[0] - c[0]) * d[0] + (p[1] - c[1]) * d[1]
        }
    };
    let (cx, cy) = ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0);
    let mut prev = match side {
        Side::Bottom => [cx, b[1]],
        Side::Top => [cx, b[3]],
        Side::Left => [b[0], cy],
        Side::Right => [b[2], cy],
        _ => diag.expect("a diagonal side").0,
    };
    // (path, start point, end point, height term) of every candidate, in tie order.
    let mut cands: Vec<(usize, Point, Point, f64)> = Vec::new();
    for (i, p) in paths.iter().enumerate() {
        if p.closed {
            for k in 0..p.points.len() - 1 {
                let v = p.points[k];
                cands.push((i, v, v, w * (h(v) + h(v))));
            }
        } else {
            let z = w * (h(p.start()) + h(p.end()));
            cands.push((i, p.start(), p.end(), z));
            cands.push((i, p.end(), p.start(), z));
        }
    }
    let mut done = vec![false; paths.len()];
    let mut out = Vec::new();
    for _ in 0..paths.len() {
        let mut best: Option<(f64, usize)> = None;
        for (k, c) in cands.iter().enumerate() {
            if done[c.0] {
                continue;
            }
            let r = dist(prev, c.1) + c.3;
            if best.is_none_or(|(b, _)| r < b) {
                best = Some((r, k));
            }
        }
        let (_, k) = best.expect("a path remains");
        let c = cands[k];
        done[c.0] = true;
        out.push((paths[c.0].id.clone(), c.1));
        prev = c.2;
    }
    out
}

fn fast(paths: Vec<Path>, w: f64, side: Side) -> Vec<(String, Point)> {
    let opts = Options {
        height_weight: w,
        from: side,
        ..Options::default()
    };
    let (d, _) = sort::run(doc_of(paths), &opts, &mut muralist::report::Quiet).expect("sorts");
    d.paths.iter().map(|p| (p.id.clone(), p.start())).collect()
}

fn arb_paths() -> impl Strategy<Value = Vec<Path>> {
    // Small integer grids make many exact ties, so the tie-breaking is tested too.
    let pt = (0i32..7, 0i32..7).prop_map(|(x, y)| [f64::from(x), f64::from(y)]);
    let path = (proptest::collection::vec(pt, 2..5), proptest::bool::weighted(0.2));
    proptest::collection::vec(path, 1..40).prop_map(|ps| {
        ps.into_iter()
            .enumerate()
            .map(|(i, (pts, is_loop))| {
                if is_loop {
                    closed(&format!("p{i}"), &pts)
                } else {
                    line(&format!("p{i}"), &pts)
                }
            })
            .collect()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// The R-tree search gives exactly the naive scan's order, ties included.
    #[test]
    fn height_order_equals_the_naive_scan(
        paths in arb_paths(),
        w in prop::sample::select(vec![0.0, 0.5, 1.0, 2.0, 3.0]),
        side in prop::sample::select(vec![Side::Bottom, Side::Top, Side::Left, Side::Right, Side::TopRight, Side::BottomLeft]),
    ) {
        // A diagonal needs a box that is not a single point.
        let b = doc::bounds_of(paths.iter().flat_map(|p| p.points.iter())).unwrap();
        prop_assume!(b[0] < b[2] || b[1] < b[3]);
        prop_assert_eq!(fast(paths.clone(), w, side), naive(&paths, w, side));
    }
}

/// Seeded scattered strokes and arcs, some loops, over a 6 m x 3 m wall, as read back from JSON
/// (serde_json's float parsing may move a coordinate by an ulp, and the binary sees what it reads).
fn scattered(n: usize, seed: u64) -> Vec<Path> {
    let d = doc_of(scattered_raw(n, seed));
    doc::read_str(&doc::write_string(&d)).expect("valid").paths
}

fn scattered_raw(n: usize, seed: u64) -> Vec<Path> {
    let mut s = seed;
    let mut f = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|i| {
            let c = [0.5 + 5.0 * f(), 0.5 + 2.0 * f()];
            let a = std::f64::consts::TAU * f();
            let r = 0.05 + 0.3 * f();
            if i % 7 == 3 {
                let pts: Vec<Point> = (0..8)
                    .map(|k| {
                        let t = a + std::f64::consts::TAU * k as f64 / 8.0;
                        [c[0] + r * t.cos(), c[1] + r * t.sin()]
                    })
                    .collect();
                closed(&format!("p{i}"), &pts)
            } else {
                let pts: Vec<Point> = (0..4)
                    .map(|k| {
                        let t = a + 0.4 * k as f64;
                        [c[0] + r * t.cos(), c[1] + r * t.sin()]
                    })
                    .collect();
                line(&format!("p{i}"), &pts)
            }
        })
        .collect()
}

/// Every output path is an input path, whole: the same points, reversed, or (a loop) rotated.
fn assert_same_paths(input: &[Path], output: &[Path]) {
    assert_eq!(input.len(), output.len());
    for p in output {
        let q = input.iter().find(|q| q.id == p.id).expect("ids are kept");
        if q.closed {
            let mut a: Vec<_> = p.points[..p.points.len() - 1]
                .iter()
                .map(|v| v.map(f64::to_bits))
                .collect();
            let mut b: Vec<_> = q.points[..q.points.len() - 1]
                .iter()
                .map(|v| v.map(f64::to_bits))
                .collect();
            a.sort();
            b.sort();
            assert_eq!(a, b, "{} keeps its vertices", p.id);
            assert_eq!(p.start(), p.end(), "{} stays closed", p.id);
        } else {
            let mut r = q.points.clone();
            r.reverse();
            assert!(p.points == q.points || p.points == r, "{} is whole", p.id);
        }
    }
}

#[test]
fn binary_matches_the_naive_scan_and_paints_bottom_up() {
    let paths = scattered(400, 7);
    let out = common::run_doc(EXE, &[], &json(&doc_of(paths.clone())));
    let got: Vec<(String, Point)> = out.paths.iter().map(|p| (p.id.clone(), p.start())).collect();
    assert_eq!(got, naive(&paths, 1.0, Side::Bottom));
    assert_same_paths(&paths, &out.paths);
    // Bottom to top: the mean height of the first quarter is well below that of the last.
    let mean_y = |ps: &[Path]| ps.iter().map(|p| p.start()[1]).sum::<f64>() / ps.len() as f64;
    assert!(mean_y(&out.paths[..100]) + 1.0 < mean_y(&out.paths[300..]));
}

#[test]
fn travel_objective_beats_the_greedy_and_keeps_geometry() {
    let paths = scattered(600, 11);
    let input = json(&doc_of(paths.clone()));
    let greedy = common::run_doc(EXE, &["--height-weight", "0"], &input);
    let res = common::run(EXE, &["--objective", "travel", "--improve-seconds", "30"], &input);
    assert!(res.status.success(), "{}", common::stderr(&res));
    let err = common::stderr(&res);
    assert!(err.contains("travel") && err.contains("2-opt"), "{err}");
    let out = doc::read_str(&String::from_utf8(res.stdout).unwrap()).unwrap();
    assert_same_paths(&paths, &out.paths);
    let (t_in, t_greedy, t_out) = (
        sort::travel(&paths),
        sort::travel(&greedy.paths),
        sort::travel(&out.paths),
    );
    assert!(t_out < 0.95 * t_greedy, "improved {t_out} vs greedy {t_greedy}");
    assert!(t_greedy < 0.2 * t_in, "greedy {t_greedy} vs input {t_in}");
}

#[test]
fn travel_objective_is_deterministic_when_it_converges() {
    let input = json(&doc_of(scattered(300, 3)));
    let args = ["--objective", "travel", "--improve-seconds", "60"];
    let a = common::run_doc(EXE, &args, &input);
    let b = common::run_doc(EXE, &args, &input);
    assert_eq!(a.paths, b.paths);
}

#[test]
fn loops_start_at_their_best_vertex_under_travel() {
    // Two strokes with a square loop between them: the loop must be entered and left at the
    // corner next to the strokes' ends, costing no travel beyond the gaps.
    let paths = vec![
        line("a", &[[0.0, 0.0], [1.0, 0.0]]),
        closed("sq", &[[3.0, 1.0], [2.0, 1.0], [2.0, 0.0], [3.0, 0.0]]),
        line("b", &[[2.0, -0.5], [2.0, -2.0]]),
    ];
    let out = common::run_doc(EXE, &["--objective", "travel"], &json(&doc_of(paths.clone())));
    assert_same_paths(&paths, &out.paths);
    let sq = out.paths.iter().find(|p| p.id == "sq").unwrap();
    assert_eq!(sq.start(), [2.0, 0.0]);
    assert!(
        (sort::travel(&out.paths) - 1.5).abs() < 1e-9,
        "{}",
        sort::travel(&out.paths)
    );
}

#[test]
fn colours_stay_together_in_the_given_order() {
    let mut paths = scattered(60, 5);
    let colours = [Color([0xaa, 0, 0]), Color([0, 0xff, 0]), Color([0, 0, 0xff])];
    for (i, p) in paths.iter_mut().enumerate() {
        p.color = colours[i % 3];
    }
    for objective in ["height", "travel"] {
        let out = common::run_doc(
            EXE,
            &[
                "--objective",
                objective,
                "--color-order",
                "#0000ff,#aa0000,#00ff00",
            ],
            &json(&doc_of(paths.clone())),
        );
        let seq: Vec<Color> = out.paths.iter().map(|p| p.color).collect();
        let expect: Vec<Color> = [colours[2], colours[0], colours[1]]
            .iter()
            .flat_map(|c| std::iter::repeat_n(*c, 20))
            .collect();
        assert_eq!(seq, expect, "{objective}");
    }
}

#[test]
fn regions_are_refused_unless_allowed_and_flights_are_dropped() {
    let mut d = doc_of(vec![
        line("a", &[[0.0, 0.0], [1.0, 0.0]]),
        line("b", &[[3.0, 0.0], [2.0, 0.0]]),
    ]);
    d.regions.push(muralist::doc::Region {
        id: "r1".into(),
        color: Color::BLACK,
        fill_rule: muralist::doc::FillRule::Nonzero,
        rings: vec![vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]],
        source: None,
        layer: None,
        extra: Default::default(),
    });
    let res = common::run(EXE, &[], &json(&d));
    assert_eq!(res.status.code(), Some(2));
    assert!(
        common::stderr(&res).contains("run infill first"),
        "{}",
        common::stderr(&res)
    );

    d.flights.push(muralist::doc::Flight {
        paths: [0, 2],
        color: Color::BLACK,
        paint_g: 10.0,
        time_s: 20.0,
        can: None,
        fresh_can: None,
        limit: None,
        extra: Default::default(),
    });
    let res = common::run(EXE, &["--allow-regions"], &json(&d));
    assert!(res.status.success(), "{}", common::stderr(&res));
    assert!(common::stderr(&res).contains("flights"));
    let out = doc::read_str(&String::from_utf8(res.stdout).unwrap()).unwrap();
    assert!(out.flights.is_empty());
    assert_eq!(out.regions, d.regions);
}

#[test]
fn reversing_swaps_leads_and_drops_spray_and_unknown_fields_survive() {
    // From the bottom centre (1.5, 0), "b" is nearer by its last point, so it is reversed.
    let mut a = line("a", &[[1.0, 0.0], [0.0, 0.0]]);
    let mut b = line("b", &[[3.0, 0.0], [1.6, 0.0]]);
    let spray = Spray {
        on: 0.1,
        off: 1.2,
        latency: 0.1,
        close_latency: None,
        extra: Default::default(),
    };
    a.spray = Some(spray.clone());
    b.spray = Some(spray);
    b.lead_in = Some(vec![[3.3, 0.0], [3.0, 0.0]]);
    b.extra.insert("note".into(), serde_json::json!("keep me"));
    let mut d = doc_of(vec![a, b]);
    d.extra.insert("client".into(), serde_json::json!({"name": "x"}));
    let out = common::run_doc(EXE, &[], &json(&d));
    assert_eq!(out.paths[0].id, "b");
    assert_eq!(out.paths[0].points, vec![[1.6, 0.0], [3.0, 0.0]]);
    assert_eq!(out.paths[0].lead_out, Some(vec![[3.0, 0.0], [3.3, 0.0]]));
    assert_eq!(out.paths[0].spray, None);
    assert_eq!(
        out.paths[0].extra.get("note"),
        Some(&serde_json::json!("keep me"))
    );
    assert!(
        out.paths[1].spray.is_some(),
        "a path kept in its direction keeps its spray"
    );
    assert_eq!(out.extra.get("client"), d.extra.get("client"));
    assert_eq!(out.history.last().map(|h| h.tool.as_str()), Some("sort-paths"));
}

#[test]
fn start_and_from_choose_where_painting_begins() {
    let paths = scattered(80, 9);
    let input = json(&doc_of(paths.clone()));
    let out = common::run_doc(EXE, &["--start", "6,3", "--height-weight", "0"], &input);
    // With no height terms, the first path starts at the candidate nearest (6, 3).
    let nearest = paths
        .iter()
        .flat_map(|p| {
            if p.closed {
                p.points.clone()
            } else {
                vec![p.start(), p.end()]
            }
        })
        .map(|q| dist(q, [6.0, 3.0]))
        .fold(f64::INFINITY, f64::min);
    assert!((dist(out.paths[0].start(), [6.0, 3.0]) - nearest).abs() < 1e-12);
    // With them (the default), the first pick weighs height too: it is the least rank from
    // (6, 3), and it starts lower than the nearest candidate would.
    let ranked = common::run_doc(EXE, &["--start", "6,3"], &input);
    let b = doc::bounds_of(paths.iter().flat_map(|p| p.points.iter())).unwrap();
    let rank = |p: &Path| {
        let h = |q: Point| q[1] - b[1];
        let z = if p.closed {
            2.0 * h(p.start())
        } else {
            h(p.start()) + h(p.end())
        };
        dist(p.start(), [6.0, 3.0]) + z
    };
    let first = &ranked.paths[0];
    let best = paths
        .iter()
        .flat_map(|p| {
            let mut v = vec![];
            if p.closed {
                for k in 0..p.points.len() - 1 {
                    let mut q = p.clone();
                    q.points = [&p.points[k..p.points.len() - 1], &p.points[..=k]].concat();
                    v.push(q);
                }
            } else {
                let mut r = p.clone();
                r.points.reverse();
                v.push(p.clone());
                v.push(r);
            }
            v
        })
        .map(|p| rank(&p))
        .fold(f64::INFINITY, f64::min);
    assert!((rank(first) - best).abs() < 1e-9, "{} vs {best}", rank(first));
    let top = common::run_doc(EXE, &["--from", "upper-right"], &input);
    let got: Vec<(String, Point)> = top.paths.iter().map(|p| (p.id.clone(), p.start())).collect();
    assert_eq!(got, naive(&paths, 1.0, Side::TopRight));
}

#[test]
fn bad_input_and_arguments_exit_2() {
    let ok = json(&doc_of(vec![line("a", &[[0.0, 0.0], [1.0, 0.0]])]));
    for (args, input, what) in [
        (&[][..], &b"{\"format\": \"something else\"}"[..], "format"),
        (&[][..], &b"not json"[..], "JSON"),
        (&["--height-weight=-1"][..], &ok[..], "height-weight"),
        (&["--start", "3"][..], &ok[..], "X,Y"),
        (&["--start", "nan,1"][..], &ok[..], "finite"),
        (&["--color-order", "red"][..], &ok[..], "#rrggbb"),
        (&["--from", "middle"][..], &ok[..], "middle"),
        (&["--improve-seconds=-2"][..], &ok[..], "improve-seconds"),
        (&["--improve-seconds", "1e30"][..], &ok[..], "improve-seconds"),
        (&["--improve-seconds", "inf"][..], &ok[..], "improve-seconds"),
    ] {
        let res = common::run(EXE, args, input);
        assert_eq!(res.status.code(), Some(2), "{args:?}: {}", common::stderr(&res));
        assert!(
            common::stderr(&res).contains(what),
            "{args:?}: {}",
            common::stderr(&res)
        );
    }
}

#[test]
fn an_empty_document_passes_through() {
    let out = common::run_doc(EXE, &["--objective", "travel"], &json(&Document::default()));
    assert!(out.paths.is_empty());
}

#[test]
fn one_path_reports_no_negative_zero_travel() {
    // Its travel is a sum of nothing, -0 in Rust: printed as 0.00.
    for objective in ["height", "travel"] {
        let d = doc_of(vec![line("a", &[[1.0, 1.0], [2.0, 1.0]])]);
        let out = common::run(EXE, &["--objective", objective], &json(&d));
        let err = common::stderr(&out);
        assert!(out.status.success(), "{err}");
        assert!(
            err.contains("1 path(s): travel 0.00 m -> 0.00 m") && !err.contains("-0.00"),
            "{err}"
        );
    }
}

#[test]
fn objective_travel_library_call_reports_convergence() {
    let opts = Options {
        objective: Objective::Travel,
        improve: std::time::Duration::from_secs(30),
        ..Options::default()
    };
    let (_, s) = sort::run(doc_of(scattered(200, 1)), &opts, &mut muralist::report::Quiet).unwrap();
    assert!(s.converged);
    assert!(s.travel_after < s.travel_before);
}

/// Real shapes: the rings of every 25th simple-icons icon (through svg2paths) as closed paths
/// plus their first halves as open ones. The height order equals the naive scan, and the travel
/// order keeps every path whole.
#[test]
fn corpus_icons_sort_exactly_and_keep_their_geometry() {
    let Some(corpus) = common::corpus() else { return };
    let mut icons: Vec<_> = std::fs::read_dir(corpus.join("simple-icons/icons"))
        .expect("the icons directory")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "svg"))
        .collect();
    icons.sort();
    let svg2paths = env!("CARGO_BIN_EXE_svg2paths");
    let mut checked = 0;
    for icon in icons.iter().step_by(25) {
        let res = common::run(svg2paths, &["--width", "3", icon.to_str().unwrap()], b"");
        if !res.status.success() {
            continue; // svg2paths' own tests judge what it refuses
        }
        let d = doc::read_str(&String::from_utf8(res.stdout).unwrap()).unwrap();
        let mut paths = Vec::new();
        for r in &d.regions {
            for (j, ring) in r.rings.iter().enumerate() {
                let mut ring = ring.clone();
                ring.dedup();
                if ring.len() < 3 {
                    continue;
                }
                paths.push(closed(&format!("{}.{j}", r.id), &ring));
                let half = &ring[..ring.len() / 2 + 1];
                paths.push(line(&format!("{}.{j}h", r.id), half));
            }
        }
        if paths.is_empty() {
            continue;
        }
        // What the binary will read.
        let input = doc::write_string(&doc_of(paths));
        let paths = doc::read_str(&input).unwrap().paths;
        let out = common::run_doc(EXE, &[], input.as_bytes());
        let got: Vec<(String, Point)> = out.paths.iter().map(|p| (p.id.clone(), p.start())).collect();
        assert_eq!(got, naive(&paths, 1.0, Side::Bottom), "{}", icon.display());
        let out = common::run_doc(EXE, &["--objective", "travel"], input.as_bytes());
        assert_same_paths(&paths, &out.paths);
        checked += 1;
    }
    assert!(checked > 50, "only {checked} icons checked");
}
