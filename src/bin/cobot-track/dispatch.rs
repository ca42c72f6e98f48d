//! The arguments made into the pipeline's options, and the calls.

use anyhow::{Context, Result};

use cobot_track::config::sweep::Shard;
use cobot_track::pipeline::{self, LoadOptions, Outcome};
use cobot_track::util::fsguard;

use crate::args::*;

fn cmd_model(a: &ModelArgs, load: &LoadOptions) -> Result<Outcome> {
    use pipeline::model::{model, model_states, State};
    if let Some(file) = &a.states {
        let arm = pipeline::model::arm_flags(&a.joints, &a.joint_map)?;
        let out = model_states(&a.nominal, &a.armature, file, &arm, load)?;
        cobot_track::outln!("{}", serde_json::to_string(&out)?);
        return Ok(Outcome::Done);
    }
    let mujoco = a
        .plant
        .as_deref()
        .or(a.mujoco.then_some(a.nominal.as_path()));
    let state = State {
        q: a.q.clone(),
        qd: a.qd.clone(),
        v: (!a.v.is_empty()).then(|| a.v.clone()),
        a: (!a.a.is_empty()).then(|| a.a.clone()),
    };
    let arm = pipeline::model::arm_flags(&a.joints, &a.joint_map)?;
    let out = model(&a.nominal, &a.armature, &state, mujoco, &arm, load)?;
    cobot_track::outln!("{}", serde_json::to_string_pretty(&out)?);
    Ok(Outcome::Done)
}

fn reproduce_options(
    p: &PaperArgs,
    video: bool,
    studies: bool,
) -> pipeline::reproduce::ReproduceOptions {
    pipeline::reproduce::ReproduceOptions {
        scenarios: p.scenarios.clone(),
        force: p.force,
        resume: p.resume,
        video,
        studies,
    }
}

fn cmd_study(a: &StudyArgs, load: &LoadOptions) -> Result<Outcome> {
    use cobot_track::config::learning::LearnScheme;
    let Some(what) = &a.what else {
        let opts = reproduce_options(&a.all.paper, false, true);
        return Ok(pipeline::reproduce::reproduce(&a.all.out, &opts, load)?);
    };
    match what {
        StudyCommand::Tuners(t) => {
            if !t.from.is_empty() {
                return Ok(pipeline::study::render_from(&t.from, &t.out, t.force)?);
            }
            let mut o = pipeline::study::StudyOptions::new(t.quick);
            o.scenarios = t.scenarios.clone();
            o.seeds = t.seeds.unwrap_or(o.seeds);
            o.budget = t.budget.unwrap_or(o.budget);
            o.held_out = t.held_out.unwrap_or(o.held_out);
            if !t.schemes.is_empty() {
                o.schemes = t
                    .schemes
                    .iter()
                    .map(|s| LearnScheme::parse(s).map_err(|e| anyhow::anyhow!("--schemes: {e}")))
                    .collect::<Result<_>>()?;
            }
            o.arms = t.arms.clone();
            o.threads = t.threads;
            o.force = t.force;
            Ok(pipeline::study::study_tuners(&t.out, &o, load)?)
        }
        StudyCommand::HeldoutPlant(h) => Ok(pipeline::heldout::write_held_out_plant(
            &h.set, h.index, &h.on, &h.out, load,
        )?),
        StudyCommand::Margins(m) => Ok(pipeline::margins::study_margins(
            &m.out,
            &pipeline::margins::MarginsOptions {
                scenarios: m.scenarios.clone(),
                quick: m.quick,
                threads: m.threads,
                force: m.force,
            },
            load,
        )?),
        StudyCommand::Uncertainty(u) => Ok(pipeline::uncertainty::study_uncertainty(
            &u.scenario,
            &u.out,
            u.plants,
            u.threads,
            u.force,
            load,
        )?),
        StudyCommand::Functions(f) => {
            use cobot_track::tune::functions::{run_function, FunctionRun, TestFunction};
            let r = run_function(&FunctionRun {
                scheme: LearnScheme::parse(&f.scheme)
                    .map_err(|e| anyhow::anyhow!("--scheme: {e}"))?,
                function: TestFunction::parse(&f.function)
                    .map_err(|e| anyhow::anyhow!("--function: {e}"))?,
                dim: f.dim,
                x0: f.x0,
                lower: f.lower,
                upper: f.upper,
                sigma0: f.sigma0,
                population: f.population,
                initial: f.initial,
                budget: f.budget,
                target: f.target,
                seeds: f.seeds,
            })?;
            cobot_track::outln!("{}", serde_json::to_string(&r)?);
            Ok(Outcome::Done)
        }
    }
}

fn cmd_bench(a: &BenchArgs, load: &LoadOptions) -> Result<Outcome> {
    fsguard::cap_count("--repeat", a.repeat as u64, fsguard::MAX_REPEAT)?;
    if let Some(file) = &a.scenario {
        let b = pipeline::bench::bench_scenario(file, a.repeat, load)?;
        if a.json {
            cobot_track::outln!("{}", serde_json::to_string_pretty(&b)?);
        } else {
            cobot_track::out!("{}", pipeline::bench::bench_scenario_table(&b));
        }
        return Ok(Outcome::Done);
    }
    let opts = pipeline::bench::BenchOptions {
        repeat: a.repeat,
        reproduce: !a.no_reproduce,
    };
    let b = pipeline::bench::bench(&a.scenarios, &opts, load)?;
    if a.json {
        cobot_track::outln!("{}", serde_json::to_string_pretty(&b)?);
    } else {
        cobot_track::out!("{}", pipeline::bench::bench_table(&b));
    }
    Ok(Outcome::Done)
}

fn cmd_render(a: &RenderArgs, load: &LoadOptions) -> Result<Outcome> {
    let opts = pipeline::render::render_options(a.fps, a.width, a.height)?;
    let (dir, summary) =
        pipeline::render::render(&a.scenario, &a.controller, &a.out, a.force, &opts, load)?;
    cobot_track::outln!(
        "rendered {} frames of {} ({}x{} at {} fps) into {}{}",
        summary.frames,
        a.controller,
        opts.width,
        opts.height,
        opts.fps,
        dir.display(),
        if summary.mp4.is_some() {
            " (PNG, GIF, MP4)"
        } else {
            " (PNG, GIF; no ffmpeg on PATH for an MP4)"
        }
    );
    Ok(Outcome::Done)
}

fn cmd_sweep(a: &SweepArgs, load: &LoadOptions) -> Result<Outcome> {
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard { index: 0, count: 1 },
    };
    let opts = pipeline::sweep::SweepOptions {
        samples: a.samples,
        threads: a.threads,
        shard,
        force: a.force,
        resume: a.resume,
        keep_current: a.keep_current,
    };
    Ok(pipeline::sweep::sweep(&a.scenario, &a.out, &opts, load)?)
}

pub(crate) fn dispatch(command: &Command, load: &LoadOptions) -> Result<Outcome> {
    Ok(match command {
        Command::Model(a) => cmd_model(a, load)?,
        Command::Run(a) => pipeline::run::run(&a.scenario, &a.out, a.force, load)?.1,
        Command::Bound(a) => {
            let kappas = if a.kappa.is_empty() {
                pipeline::bound::DEFAULT_KAPPAS.to_vec()
            } else {
                a.kappa.clone()
            };
            pipeline::bound::bound(&a.scenario, &a.out, a.force, &kappas, load)?.1
        }
        Command::Learn(a) => {
            let opts = pipeline::learn::LearnOptions {
                resume: a.resume,
                iterations: a.iterations,
            };
            match &a.pareto {
                Some(rhos) => pipeline::learn::pareto(
                    &a.scenario,
                    &a.out,
                    a.force,
                    &opts,
                    rhos,
                    a.threads,
                    load,
                )?,
                None => {
                    pipeline::learn::learn_on(&a.scenario, &a.out, a.force, &opts, a.threads, load)?
                }
            }
        }
        Command::Reproduce(a) => {
            if a.quick {
                anyhow::bail!(
                    "--quick: reproduce no longer runs the held-out plants or the sensitivity \
                     variants, so there is nothing to skip; they run with `cobot-track study --out DIR`"
                );
            }
            let opts = reproduce_options(&a.paper, !a.no_video, false);
            pipeline::reproduce::reproduce(&a.out, &opts, load)?
        }
        Command::Bench(a) => cmd_bench(a, load)?,
        Command::Study(a) => cmd_study(a, load)?,
        Command::Instructions(a) => {
            let opts = pipeline::instructions::InstructionOptions {
                controller: a.controller.clone(),
                model_torque_calls: a.model_torque_calls,
                learning: a.learning.clone(),
            };
            let out = pipeline::instructions::instructions(&a.scenario, &opts, load)?;
            cobot_track::outln!("{}", serde_json::to_string(&out)?);
            Outcome::Done
        }
        Command::Check(a) => {
            let opts = pipeline::check::CheckOptions {
                update: a.update,
                junit: a.junit.clone(),
                force: a.force,
            };
            pipeline::check::check(&a.scenarios, &a.baseline, &opts, load)?
        }
        Command::Render(a) => cmd_render(a, load)?,
        Command::Sweep(a) => cmd_sweep(a, load)?,
        Command::SweepMerge(a) => {
            pipeline::sweep::merge(&a.shards, &a.out, a.force)?;
            Outcome::Done
        }
        Command::Inventory(a) => {
            pipeline::run::inventory_of(&a.scenario, a.out.as_deref(), a.force, load)
                .context("writing the inventory")?;
            Outcome::Done
        }
    })
}
