//! `fly`: the mission executive that paints a plan (see docs/tools/fly.md).

use clap::ValueEnum;
use muralist::error::{Error, Result};
use muralist::fly::log::FlightLog;
use muralist::fly::operator::{Keys, Voice};
use muralist::fly::run::{RunIo, run};
use muralist::fly::safety::BatteryLimits;
use muralist::fly::select::{Choice, select};
use muralist::fly::source::{AutopilotPose, WallDistance};
use muralist::fly::state::State;
use muralist::fly::{Controller, Executive, Options, Outcome};
use muralist::mav::frame::WallFrame;
use muralist::mav::{Address, Link};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Debug, Clone, Copy, ValueEnum)]
enum WallSource {
    /// The forward DISTANCE_SENSOR (the LiDAR).
    Sensor,
    /// The position estimate (autopilots without a rangefinder on the wall, e.g. SITL).
    Position,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Law {
    /// Velocity setpoints at constant tangential speed, PID across the path and to the wall.
    Fly,
    /// The baseline: position setpoints moving along the path (for benchmarks).
    Waypoint,
}

/// The library's defaults, the one place they are written (the flags show them).
fn d() -> Options {
    Options::default()
}

#[derive(clap::Parser, Debug)]
#[command(
    name = "fly",
    version,
    about = "Fly and paint a plan with the drone over MAVLink (ArduPilot Copter, or sim)",
    after_help = "Examples:\n  fly --connect udpout:127.0.0.1:14550 --paths 0..40 < plan.json\n  fly --connect serial:/dev/ttyAMA0:921600 --flight 2 plan.json\n  fly --connect tcp:127.0.0.1:5760 --wall-distance position --wall-origin 10,0,0 --resume plan.json\n\n\
                  A key in fly's terminal (or Ctrl-C) closes the valve, flies to the start and lands; a second\n\
                  one lands where the drone is. Exit 0: done (or stopped by the operator and landed); 1: the\n\
                  flight could not go on (pilot takeover, failsafe, battery, paint, a refusal); 2: bad input."
)]
struct Args {
    /// The plan (a path document from plan-spray); `-` reads stdin.
    #[arg(value_name = "PLAN", default_value = "-")]
    plan: PathBuf,
    /// MAVLink address of the flight controller: udpout:HOST:PORT, tcpout:HOST:PORT (tcp:), udpin:, serial:DEVICE:BAUD.
    #[arg(long, value_name = "URL")]
    connect: String,
    /// Allow a network address that is not loopback.
    #[arg(long)]
    allow_remote: bool,
    // What to paint (without any: the whole plan, when it is one flight).
    #[command(flatten)]
    choice: Choice,
    /// The state file (default: beside the plan, PLAN.fly-state.json; fly-state.json for stdin).
    #[arg(long, value_name = "FILE")]
    state: Option<PathBuf>,
    /// Continue from the state file exactly where paint stopped.
    #[arg(long)]
    resume: bool,
    /// Fly without asking for confirmation.
    #[arg(long)]
    yes: bool,
    /// The flight log, MCAP (default: beside the state file, PLAN.fly-N.mcap, a new N each run).
    #[arg(long, value_name = "FILE", conflicts_with = "no_log")]
    log: Option<PathBuf>,
    /// Write no flight log.
    #[arg(long)]
    no_log: bool,
    /// Speak every warning and action through espeak-ng.
    #[arg(long)]
    voice: bool,
    /// Where the wall distance comes from.
    #[arg(long, value_enum, default_value = "sensor")]
    wall_distance: WallSource,
    /// The wall frame's origin in the autopilot's local frame, N,E,D metres (SITL: from its take-off point).
    #[arg(
        long,
        value_name = "N,E,D",
        default_value = "0,0,0",
        allow_hyphen_values = true,
        value_parser = muralist::args::Numbers::<3>
    )]
    wall_origin: [f64; 3],
    /// The NED heading of the wall's x axis, degrees clockwise from north (or with a unit:
    /// 90deg, 1.57rad).
    #[arg(long, value_name = "DEG", default_value_t = 0.0, allow_hyphen_values = true, value_parser = muralist::args::degrees)]
    wall_heading: f64,
    /// Spray nozzle offset from the centre of mass, body FORWARD,RIGHT,UP metres (the seed
    /// drone's boom: rig::Rig::SEED).
    #[arg(
        long,
        value_name = "F,R,U",
        default_value = muralist::args::list(&d().nozzle),
        allow_hyphen_values = true,
        value_parser = muralist::args::Numbers::<3>
    )]
    nozzle: [f64; 3],
    /// Where the paint lands against where the nozzle points, wall X,Y metres (right, up):
    /// `score`'s `aim` line after a flight (the downwash puts it a few mm low); fly aims that
    /// much the other way.
    #[arg(
        long,
        value_name = "X,Y",
        default_value = "0,0",
        allow_hyphen_values = true,
        value_parser = muralist::args::Numbers::<2>
    )]
    aim_offset: [f64; 2],
    /// Nozzle to wall while painting, metres: 0.05-0.10 (the caps' window; their footprints
    /// are for 0.075).
    #[arg(long, value_name = "M", default_value_t = d().spray_distance, value_parser = muralist::args::positive_metres, allow_negative_numbers = true)]
    spray_distance: f64,
    /// Centre of mass to wall between paths, metres.
    #[arg(long, value_name = "M", default_value_t = d().transit_distance, value_parser = muralist::args::positive_metres, allow_negative_numbers = true)]
    transit_distance: f64,
    /// Longest hop from the end of a pass to the next run-up flown along the wall at the
    /// standoff instead of backing off to --transit-distance, metres (0: always back off).
    #[arg(long, value_name = "M", default_value_t = d().hop_distance, value_parser = muralist::args::non_negative_metres, allow_negative_numbers = true)]
    hop_distance: f64,
    /// Take-off height above the ground, metres.
    #[arg(long, value_name = "M", default_value_t = d().takeoff_height, value_parser = muralist::args::positive_metres, allow_negative_numbers = true)]
    takeoff_height: f64,
    /// Lowest height above the ground of any flown line, metres.
    #[arg(long, value_name = "M", default_value_t = d().min_height, value_parser = muralist::args::non_negative_metres, allow_negative_numbers = true)]
    min_height: f64,
    /// Speed between paths, m/s.
    #[arg(long, value_name = "M/S", default_value_t = d().travel_speed, value_parser = muralist::args::positive, allow_negative_numbers = true)]
    travel_speed: f64,
    /// Servo output of the valve (its SERVOn_FUNCTION must be 0).
    #[arg(long, value_name = "N", default_value_t = d().spray_servo, allow_negative_numbers = true)]
    spray_servo: u8,
    /// PWM that presses the valve, µs.
    #[arg(long, value_name = "US", default_value_t = d().pwm_pressed, allow_negative_numbers = true)]
    pwm_pressed: u16,
    /// PWM that releases the valve, µs.
    #[arg(long, value_name = "US", default_value_t = d().pwm_released, allow_negative_numbers = true)]
    pwm_released: u16,
    /// Retries of a path whose spray could not start, or was interrupted, before it is skipped.
    #[arg(long, value_name = "N", default_value_t = d().retries, allow_negative_numbers = true)]
    retries: u32,
    /// Largest cross-track error at the valve trigger, metres (1.5x interrupts the paint).
    #[arg(long, value_name = "M", default_value_t = d().max_cross_track, value_parser = muralist::args::positive_metres, allow_negative_numbers = true)]
    max_cross_track: f64,
    /// Largest wall-distance error at the valve trigger, metres (1.5x interrupts the paint).
    #[arg(long, value_name = "M", default_value_t = d().max_distance_error, value_parser = muralist::args::positive_metres, allow_negative_numbers = true)]
    max_distance_error: f64,
    /// Largest speed error at the valve trigger, a fraction of the path's speed.
    #[arg(long, value_name = "FRACTION", default_value_t = d().max_speed_error, value_parser = muralist::args::positive, allow_negative_numbers = true)]
    max_speed_error: f64,
    /// The strongest push of the wind near the wall, m/s² (its horizontal acceleration on the
    /// drone, estimated from the attitude and velocity; 1.5 m/s² is a lean of about 9 degrees):
    /// over it paint stops and the drone backs off to --transit-distance, and it approaches
    /// only after 30 s under it.
    #[arg(long, value_name = "M/S2", default_value_t = d().max_wind_push, value_parser = muralist::args::positive, allow_negative_numbers = true)]
    max_wind_push: f64,
    /// How long to wait off the wall for the wind to calm before flying home, seconds.
    #[arg(long, value_name = "S", default_value_t = d().wind_wait, value_parser = muralist::args::positive_seconds, allow_negative_numbers = true)]
    wind_wait: f64,
    /// A position older than this is stale, seconds.
    #[arg(long, value_name = "S", default_value_t = d().stale_after, value_parser = muralist::args::positive_seconds, allow_negative_numbers = true)]
    stale_after: f64,
    /// Land when position or wall distance stays stale this long, seconds.
    #[arg(long, value_name = "S", default_value_t = d().stale_land_after, value_parser = muralist::args::positive_seconds, allow_negative_numbers = true)]
    stale_land_after: f64,
    /// No message from the vehicle for this long is a lost link, seconds.
    #[arg(long, value_name = "S", default_value_t = d().link_timeout, value_parser = muralist::args::positive_seconds, allow_negative_numbers = true)]
    link_timeout: f64,
    /// A link lost longer than this ends the flight (home and land) once it returns, seconds.
    #[arg(long, value_name = "S", default_value_t = d().link_land_after, value_parser = muralist::args::positive_seconds, allow_negative_numbers = true)]
    link_land_after: f64,
    /// GUID_TIMEOUT for the flight, seconds: how long the drone flies on along the last
    /// velocity setpoint should fly stop (killed, the companion computer down), in 0.1-5 (the
    /// autopilot's range); 0 leaves the vehicle's own. Its own value is given back at the end.
    #[arg(long, value_name = "S", default_value_t = d().guided_timeout, value_parser = guided_timeout, allow_negative_numbers = true)]
    guided_timeout: f64,
    /// How long to wait for the position estimate and for arming, seconds.
    #[arg(long, value_name = "S", default_value_t = d().ekf_timeout, value_parser = muralist::args::positive_seconds, allow_negative_numbers = true)]
    ekf_timeout: f64,
    /// Paint in the can at take-off, grams.
    #[arg(long, value_name = "G", default_value_t = d().paint_g, value_parser = muralist::args::non_negative, allow_negative_numbers = true)]
    paint_g: f64,
    /// Flow of the thin cap, g/s.
    #[arg(long, value_name = "G/S", default_value_t = d().flow, value_parser = muralist::args::positive, allow_negative_numbers = true)]
    flow: f64,
    /// Flow of the wide cap, g/s.
    #[arg(long, value_name = "G/S", default_value_t = d().fill_flow, value_parser = muralist::args::positive, allow_negative_numbers = true)]
    fill_flow: f64,
    /// Battery cells in series (default: from the first voltage).
    #[arg(long, value_name = "N")]
    cells: Option<u32>,
    /// Loaded cell voltage that must remain at the end of the way home, volts.
    #[arg(long, value_name = "V", default_value_t = d().battery.min_cell, value_parser = muralist::args::positive, allow_negative_numbers = true)]
    min_cell_voltage: f64,
    /// Battery charge held back, percent.
    #[arg(long, value_name = "PCT", default_value_t = d().battery.reserve, value_parser = muralist::args::non_negative, allow_negative_numbers = true)]
    battery_reserve: f64,
    /// Current above which fly warns, amperes.
    #[arg(long, value_name = "A", default_value_t = d().battery.max_current, value_parser = muralist::args::positive, allow_negative_numbers = true)]
    max_current: f64,
    /// Use roll and pitch from ATTITUDE for where the spray lands (the default: the nozzle sits
    /// 0.6 m ahead of the centre of mass on its boom, so a tilt of 1 degree moves the spray
    /// point 1 cm). Kept for scripts; see --no-tilt-compensation.
    #[arg(long, conflicts_with = "no_tilt_compensation")]
    tilt_compensation: bool,
    /// Place the spray point from the yaw only, as if the drone flew level.
    #[arg(long)]
    no_tilt_compensation: bool,
    /// The control law while painting.
    #[arg(long, value_enum, default_value = "fly")]
    controller: Law,
    #[command(flatten)]
    sensors: muralist::fly::fused::SensorFlags,
}

fn options(a: &Args) -> Result<Options> {
    if !a.wall_heading.is_finite() {
        return Err(Error::Usage("--wall-heading must be finite".into()));
    }
    // Every number flag is checked by its value parser (positive, metres, seconds > 0).
    let (lo, hi) = (
        muralist::footprint::STANDOFF_MIN,
        muralist::footprint::STANDOFF_MAX,
    );
    if !(lo..=hi).contains(&a.spray_distance) {
        return Err(Error::Usage(format!(
            "--spray-distance {} m is outside the nozzle's {lo:.2}-{hi:.2} m window from the wall (closer, the jet splashes and the guard nears the wall; farther, lines land wide and faint)",
            a.spray_distance
        )));
    }
    let aim = a.aim_offset[0].hypot(a.aim_offset[1]);
    if !aim.is_finite() || aim > 0.05 {
        return Err(Error::Usage(format!(
            "--aim-offset {},{} m is more than 5 cm: it is where the paint lands against the nozzle's aim, a few millimetres, in metres (score's aim line)",
            a.aim_offset[0], a.aim_offset[1]
        )));
    }
    if !(a.paint_g.is_finite() && a.paint_g >= 0.0) {
        return Err(Error::Usage("--paint-g must be >= 0".into()));
    }
    if !(0.0..100.0).contains(&a.battery_reserve) {
        return Err(Error::Usage("--battery-reserve must be 0..100 percent".into()));
    }
    if !(1..=16).contains(&a.spray_servo) {
        return Err(Error::Usage("--spray-servo must be 1-16".into()));
    }
    if a.pwm_pressed == a.pwm_released {
        return Err(Error::Usage(
            "--pwm-pressed and --pwm-released must differ".into(),
        ));
    }
    if a.cells == Some(0) {
        return Err(Error::Usage("--cells must be at least 1".into()));
    }
    if !(a.min_height.is_finite() && a.min_height >= 0.0) {
        return Err(Error::Usage("--min-height must be >= 0".into()));
    }
    let opts = Options {
        frame: WallFrame::new(a.wall_origin, a.wall_heading),
        nozzle: a.nozzle,
        aim_offset: a.aim_offset,
        spray_distance: a.spray_distance,
        transit_distance: a.transit_distance,
        hop_distance: a.hop_distance,
        takeoff_height: a.takeoff_height,
        min_height: a.min_height,
        travel_speed: a.travel_speed,
        spray_servo: a.spray_servo,
        pwm_pressed: a.pwm_pressed,
        pwm_released: a.pwm_released,
        retries: a.retries,
        max_cross_track: a.max_cross_track,
        max_distance_error: a.max_distance_error,
        max_speed_error: a.max_speed_error,
        max_wind_push: a.max_wind_push,
        wind_wait: a.wind_wait,
        guided_timeout: a.guided_timeout,
        stale_after: a.stale_after,
        stale_land_after: a.stale_land_after,
        link_timeout: a.link_timeout,
        link_land_after: a.link_land_after,
        ekf_timeout: a.ekf_timeout,
        paint_g: a.paint_g,
        flow: a.flow,
        fill_flow: a.fill_flow,
        battery: BatteryLimits {
            cells: a.cells,
            min_cell: a.min_cell_voltage,
            warn_cell: a.min_cell_voltage + 0.1,
            reserve: a.battery_reserve,
            max_current: a.max_current,
        },
        controller: match a.controller {
            Law::Fly => Controller::Fly,
            Law::Waypoint => Controller::Waypoint,
        },
        yes: a.yes,
        tilt_compensation: a.tilt_compensation || !a.no_tilt_compensation,
        ..Options::default()
    };
    if opts.transit_distance < opts.standoff() + 0.2 {
        return Err(Error::Usage(format!(
            "--transit-distance {} m must be at least 0.2 m more than the painting standoff ({:.2} m = nozzle forward + --spray-distance)",
            opts.transit_distance,
            opts.standoff()
        )));
    }
    Ok(opts)
}

/// `PLAN.SUFFIX` beside the plan (for stdin: `fly-SUFFIX` in the current folder).
fn beside(plan: &Path, suffix: &str) -> PathBuf {
    if plan == Path::new("-") {
        PathBuf::from(format!("fly-{suffix}"))
    } else {
        let stem = plan
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "plan".into());
        plan.with_file_name(format!("{stem}.fly-{suffix}"))
    }
}

/// `--guided-timeout`: 0, or ArduPilot's GUID_TIMEOUT range 0.1-5 s.
fn guided_timeout(s: &str) -> Result<f64, String> {
    let v = muralist::args::seconds(s)?;
    if v == 0.0 || (0.1..=5.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be 0 (the vehicle's own) or 0.1-5 s, found {s}"))
    }
}

fn default_log(plan: &Path) -> PathBuf {
    (1..10_000)
        .map(|n| beside(plan, &format!("{n}.mcap")))
        .find(|p| !p.exists() && !PathBuf::from(format!("{}.part", p.display())).exists())
        .unwrap_or_else(|| beside(plan, "log.mcap"))
}

fn main() -> ExitCode {
    muralist::cli::main("fly", |cli| {
        let args: Args = cli.parse()?;
        let opts = options(&args)?;
        let doc = cli.read_document_at(&args.plan)?;
        let sel = args.choice.selection(doc.paths.len())?;
        let picked = select(&doc, &sel).map_err(|e| e.in_file(&muralist::cli::input_name(&args.plan)))?;
        let state_path = args
            .state
            .clone()
            .unwrap_or_else(|| beside(&args.plan, "state.json"));
        let plan_name = muralist::cli::input_name(&args.plan);
        let mut state = if state_path.exists() {
            if !args.resume {
                return Err(Error::Usage(format!(
                    "{} holds the progress of an earlier flight of a plan: pass --resume to continue it, or remove it to start over",
                    state_path.display()
                )));
            }
            State::load(&state_path, &doc)?
        } else if args.resume {
            return Err(Error::Usage(format!(
                "--resume: there is no state file {}",
                state_path.display()
            )));
        } else {
            State::new(&doc, &plan_name)
        };
        // Each run gives every unfinished path its retries again.
        for &i in &picked {
            if let Some(p) = state.paths.get_mut(&i) {
                p.skipped = None;
                p.retries = 0;
            }
        }
        let voice = if args.voice {
            Some(Voice::start("espeak-ng")?)
        } else {
            None
        };
        let keys = Keys::start(args.plan == Path::new("-"));
        if keys.is_none() && !args.yes {
            return Err(Error::Usage(
                "no terminal to confirm the flight on: pass --yes (then Ctrl-C or SIGTERM stops the work)"
                    .into(),
            ));
        }
        let address = Address::parse(&args.connect)?;
        address.check_loopback(args.allow_remote)?;
        let link = Link::open(&address, 255, 191)
            .map_err(|e| Error::Usage(format!("--connect {}: cannot open: {e}", args.connect)))?;
        // Writable before anything flies.
        state.save(&state_path)?;
        let log = if args.no_log {
            None
        } else {
            let p = args.log.clone().unwrap_or_else(|| default_log(&args.plan));
            Some(FlightLog::create(&p)?)
        };
        if let Some(l) = &log {
            cli.note(format!(
                "flight log: {} (state: {})",
                l.path().display(),
                state_path.display()
            ));
        }
        let signals = cli.signal_counter();
        let wall = match args.wall_distance {
            WallSource::Sensor => WallDistance::Sensor,
            WallSource::Position => WallDistance::Position,
        };
        let src: Box<dyn muralist::fly::source::PoseSource> =
            match args
                .sensors
                .open(opts.frame, args.allow_remote, &mut |w| cli.warn(w))?
            {
                Some(f) => {
                    cli.note(format!(
                        "flying on the fused camera + LiDAR pose: {}",
                        f.describe()
                    ));
                    Box::new(f)
                }
                None => Box::new(AutopilotPose::new(opts.frame, wall, opts.lidar_latency)),
            };
        let mut exec = Executive::new(opts, doc, picked.clone(), state, src);
        let mut io = RunIo {
            state_path: state_path.clone(),
            log,
            voice,
            keys,
            signals,
        };
        cli.note(format!("connecting to {address}"));
        let outcome = run(&mut exec, &link, &mut io)?;
        drop(io);
        let painted: usize = picked
            .iter()
            .filter(|&&i| exec.state.remaining(&exec.doc, i, exec.opts.min_gap).is_empty())
            .count();
        let skipped: Vec<String> = picked
            .iter()
            .filter(|&&i| exec.state.paths.get(&i).is_some_and(|p| p.skipped.is_some()))
            .map(|&i| exec.doc.paths[i].id.clone())
            .collect();
        cli.note(format!(
            "{painted} of {} path(s) painted, {} skipped{}; {:.1} g of paint used; state in {}",
            picked.len(),
            skipped.len(),
            if skipped.is_empty() {
                String::new()
            } else {
                format!(" ({})", skipped.join(", "))
            },
            exec.paint_used(),
            state_path.display()
        ));
        match outcome {
            Outcome::Finished(why) => {
                cli.note(why);
                if painted + skipped.len() < picked.len() {
                    cli.note("fly --resume continues where the paint stopped");
                }
                Ok(())
            }
            Outcome::Aborted(why) => {
                cli.note("fly --resume continues where the paint stopped");
                Err(Error::Runtime(why))
            }
        }
    })
}
