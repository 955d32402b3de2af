//! Criterion benchmarks of ATM and BU (issue 3): room 1 with wall following
//! (seed 0, about 1750 arcs), and a ten times larger echo set (seeds 0..9
//! concatenated), on the thesis grid. Only the processing is timed, as the
//! thesis timed it: arcs are made beforehand, and ATM's 3x3 dilation for
//! scoring is left out.
//!
//! `cargo bench --bench atm_bu -- --warm-up-time 1 --measurement-time 3`

use arcmap_core::atm::{self, AtmParams};
use arcmap_core::bu::{self, BuParams};
use arcmap_core::{Arc, ArcOptions, Echo, ProcessedMap};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

mod common;
use common::room1_wf_echoes as echoes;

fn arcs_of(echoes: &[Echo]) -> Vec<Arc> {
    let opts = ArcOptions::default();
    echoes
        .iter()
        .filter_map(|e| Arc::from_echo(e, &opts).ok())
        .collect()
}

fn benches(c: &mut Criterion) {
    let sets = [("room1_wf", echoes(0..1)), ("room1_wf_x10", echoes(0..10))];

    let mut group = c.benchmark_group("atm");
    for (name, (echoes, spec)) in &sets {
        let arcs = arcs_of(echoes);
        group.throughput(Throughput::Elements(arcs.len() as u64));
        let params = AtmParams::default();
        let exact = AtmParams {
            max_partners: None,
            ..AtmParams::default()
        };
        // Whether the default partner cap changed anything on this set.
        let capped = atm::reflection_points(&arcs, spec, &params);
        let all = atm::reflection_points(&arcs, spec, &exact);
        eprintln!(
            "atm {name}: {} arcs, {} points (published), cap changed {} of them",
            arcs.len(),
            capped.iter().flatten().count(),
            capped.iter().zip(&all).filter(|(a, b)| a != b).count()
        );
        if arcs.len() < 5000 {
            // The success measures of this run, for the report.
            if let Ok(world) = arcmap_sim::world_by_name("room1") {
                let atm_map =
                    atm::dilate_for_scoring(&atm::transversal_median(&arcs, spec, &params));
                let bu_map = bu::occupancy(echoes, spec, &BuParams::default());
                let thesis_params = AtmParams {
                    variant: atm::AtmVariant::ThesisSharedCells,
                    ..AtmParams::default()
                };
                let thesis_map =
                    atm::dilate_for_scoring(&atm::transversal_median(&arcs, spec, &thesis_params));
                let empty = arcmap_core::BinaryMap::empty(*spec);
                for (method, map) in [
                    ("atm", ProcessedMap::from(atm_map)),
                    ("atm_thesis_cells", ProcessedMap::from(thesis_map)),
                    ("bu", ProcessedMap::from(bu_map)),
                    ("empty", ProcessedMap::from(empty)),
                ] {
                    let m = arcmap_core::metrics::evaluate_processed(&map, &world);
                    eprintln!("measures {name} {method}: {m:?}");
                }
            }
        }
        group.bench_with_input(BenchmarkId::new("published", name), &arcs, |b, arcs| {
            b.iter(|| atm::transversal_median(arcs, spec, &params))
        });
        let cap100 = AtmParams {
            max_partners: Some(100),
            ..AtmParams::default()
        };
        group.bench_with_input(
            BenchmarkId::new("published_cap100", name),
            &arcs,
            |b, arcs| b.iter(|| atm::transversal_median(arcs, spec, &cap100)),
        );
        if arcs.len() < 5000 {
            group.bench_with_input(
                BenchmarkId::new("published_uncapped", name),
                &arcs,
                |b, arcs| b.iter(|| atm::transversal_median(arcs, spec, &exact)),
            );
        }
        let thesis = AtmParams {
            variant: atm::AtmVariant::ThesisSharedCells,
            ..AtmParams::default()
        };
        group.bench_with_input(BenchmarkId::new("thesis_cells", name), &arcs, |b, arcs| {
            b.iter(|| atm::transversal_median(arcs, spec, &thesis))
        });
    }
    group.finish();

    let mut group = c.benchmark_group("bu");
    for (name, (echoes, spec)) in &sets {
        group.throughput(Throughput::Elements(echoes.len() as u64));
        let params = BuParams::default();
        group.bench_with_input(BenchmarkId::new("occupancy", name), echoes, |b, echoes| {
            b.iter(|| bu::occupancy(echoes, spec, &params))
        });
    }
    group.finish();
}

criterion_group!(atm_bu, benches);
criterion_main!(atm_bu);
