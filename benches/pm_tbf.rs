//! Criterion benchmarks of PM and TBF (issue 11): room 1 with wall
//! following (seed 0, about 1750 echoes) and a ten times larger echo set
//! (seeds 0..9 concatenated), on the thesis grid. Only the processing is
//! timed, as for the thesis's five: arcs (PM) and range readings (TBF) are
//! made beforehand. The x10 set shows TBF's cost per echo as the density
//! grows (the partners and confirmations per echo grow with it; the bucket
//! index keeps the cost free of an all-pairs scan).
//!
//! `cargo bench --bench pm_tbf -- --warm-up-time 1 --measurement-time 3`

use arcmap_core::tbf::{self, TbfParams};
use arcmap_core::{pm, Arc, ArcOptions};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

mod common;
use common::room1_wf_echoes as echoes;

fn benches(c: &mut Criterion) {
    let sets = [("room1_wf", echoes(0..1)), ("room1_wf_x10", echoes(0..10))];
    let opts = ArcOptions::default();

    let mut group = c.benchmark_group("pm");
    for (name, (echoes, spec)) in &sets {
        let arcs: Vec<Arc> = echoes
            .iter()
            .filter_map(|e| Arc::from_echo(e, &opts).ok())
            .collect();
        group.throughput(Throughput::Elements(arcs.len() as u64));
        eprintln!(
            "{name}: {} arcs, PM marks {} cells",
            arcs.len(),
            pm::mark(&arcs, spec).count_occupied()
        );
        group.bench_with_input(BenchmarkId::from_parameter(name), &arcs, |b, arcs| {
            b.iter(|| pm::mark(arcs, spec))
        });
    }
    group.finish();

    let mut group = c.benchmark_group("tbf");
    for (name, (echoes, spec)) in &sets {
        let readings = tbf::readings_of(echoes);
        let params = TbfParams::default();
        group.throughput(Throughput::Elements(readings.len() as u64));
        // Whether the default partner cap changed anything on this set.
        let all = TbfParams {
            max_partners: None,
            ..params
        };
        let capped = tbf::points(&readings, &params);
        let uncapped = tbf::points(&readings, &all);
        eprintln!(
            "{name}: {} readings, TBF keeps {} points in {} cells; without the partner cap {} points in {} cells ({})",
            readings.len(),
            capped.len(),
            tbf::map(&readings, spec, &params).count_occupied(),
            uncapped.len(),
            tbf::map(&readings, spec, &all).count_occupied(),
            if capped == uncapped { "the same points" } else { "the cap subsampled" }
        );
        group.bench_with_input(
            BenchmarkId::from_parameter(name),
            &readings,
            |b, readings| b.iter(|| tbf::map(readings, spec, &params)),
        );
    }
    group.finish();
}

criterion_group!(pm_tbf, benches);
criterion_main!(pm_tbf);
