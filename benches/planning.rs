//! Motion planning on the fixed benchmark problem `tx40-tabletop.toml` (shared/bench): what
//! its [report] section asks over 20 seeds (success within 1 s, median time to the first
//! solution, median cost at 0.1 s and at 1 s), then criterion timings of one state validity
//! check, one certified motion check and RRT-Connect's first solution.
//!
//! cargo bench --bench planning

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};

use robotd::motion::planning::planner::{Budget, PlanReport, PlannerKind, plan};
use robotd::motion::planning::rrt_star::RrtStarSettings;
use robotd::motion::{Problem, Validity};

fn problem() -> Problem {
    Problem::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/tx40-tabletop.toml"
    )))
    .unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

fn report(kind: PlannerKind) {
    let p = problem();
    let settings = RrtStarSettings::default();
    let runs: Vec<PlanReport> = (0..20)
        .map(|seed| {
            let budget = Budget {
                time_s: 1.0,
                iterations: None,
            };
            plan(
                &p.space, &p.model, &p.start, &p.goal, kind, &settings, budget, seed,
            )
            .unwrap()
        })
        .collect();
    let ok = runs
        .iter()
        .filter(|r| r.time_to_first_solution_ms.is_some_and(|t| t <= 1000.0))
        .count();
    println!(
        "tx40-tabletop, {}, 20 seeds, 1 s each: solved {ok}/20; median first solution {:.3} ms; \
         median cost at 0.1 s {:.3} rad, at 1 s {:.3} rad",
        kind.name(),
        median(
            runs.iter()
                .filter_map(|r| r.time_to_first_solution_ms)
                .collect()
        ),
        median(runs.iter().filter_map(|r| r.cost_at_0_1s).collect()),
        median(
            runs.iter()
                .filter_map(|r| r.cost_at_1s.or(r.final_cost))
                .collect()
        ),
    );
}

fn bench(c: &mut Criterion) {
    report(PlannerKind::RrtStar);
    report(PlannerKind::RrtConnect);
    let p = problem();
    // States drawn uniformly in the bounds: about a quarter collide, as in planning.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let states: Vec<Vec<f64>> = (0..1024)
        .map(|_| {
            (0..6)
                .map(|k| rng.random_range(p.space.lower[k]..p.space.upper[k]))
                .collect()
        })
        .collect();
    let mut i = 0;
    c.bench_function("tx40_validity_check", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            p.model.is_valid(&states[i])
        })
    });
    let mut i = 0;
    c.bench_function("tx40_certified_motion_check", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            let a = &p.start;
            let d: Vec<f64> = a
                .iter()
                .zip(&states[i])
                .map(|(x, y)| x + (y - x).clamp(-0.2, 0.2))
                .collect();
            p.space.motion_valid(&p.model, a, &d)
        })
    });
    let settings = RrtStarSettings::default();
    let mut seed = 0;
    c.bench_function("tx40_rrt_connect_first_solution", |b| {
        b.iter(|| {
            seed += 1;
            let budget = Budget {
                time_s: 1.0,
                iterations: None,
            };
            plan(
                &p.space,
                &p.model,
                &p.start,
                &p.goal,
                PlannerKind::RrtConnect,
                &settings,
                budget,
                seed,
            )
            .unwrap()
            .success
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
