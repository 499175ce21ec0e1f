//! `sim`: a simulated drone, wall and spray can that speaks MAVLink like ArduPilot Copter.

use clap::Parser;
use muralist::args;
use muralist::doc::Color;
use muralist::error::{Error, Result};
use muralist::mav::Link;
use muralist::mav::frame::WallFrame;
use muralist::sim::flags;
use muralist::sim::outputs::Outputs;
use muralist::sim::paint::Nozzle;
use muralist::sim::physics::Airframe;
use muralist::sim::run::listen_address;
use muralist::sim::{Config, Fault, RunOptions, Sim, Stop};
use std::path::PathBuf;
use std::process::ExitCode;

/// The simulation's defaults, the one place they are written (the flags show them).
fn d() -> Config {
    Config::default()
}

#[derive(Parser, Debug)]
#[command(
    name = "sim",
    version,
    about = "A simulated spray-painting drone that speaks MAVLink like ArduPilot Copter",
    after_help = "Example:\n  sim --listen udpin:127.0.0.1:14550 --wind 0,0,1 --gust 0.5 --seed 7 \\\n      --fault rc-takeover@120 --wall-png wall.png --px-per-m 200 --paint-log paint.jsonl\n\n\
                  The local NED frame is the wall frame: north = x along the wall, east = d out of the\n\
                  wall, down = -y (move it with --wall-origin/--wall-heading). The drone boots disarmed on\n\
                  the ground at --start, facing the wall, armable after --boot-time (45 s) as ArduPilot, and\n\
                  streams nothing but HEARTBEAT until asked (docs/ardupilot.md).\n\
                  Outputs are written when the run ends: --duration, a crash, --exit-on-disarm, or\n\
                  SIGINT/SIGTERM. Exit 1 after a crash."
)]
struct Args {
    /// MAVLink address to listen on: udpin:HOST:PORT or tcpin:HOST:PORT (port 0: any free port).
    #[arg(long, value_name = "ADDR", default_value = "udpin:127.0.0.1:14550")]
    listen: String,
    /// Allow a listen address that is not loopback.
    #[arg(long)]
    allow_remote: bool,
    /// Seed of all random draws (wind, noise, valve jitter).
    #[arg(long, default_value_t = d().seed)]
    seed: u64,
    /// Simulated seconds per wall-clock second (1 = real time).
    #[arg(long, value_name = "N", default_value_t = 1.0)]
    speedup: f64,
    /// Stop after S seconds of simulated time, counted after --uptime (default: run until
    /// interrupted or a crash).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Stop once the drone has flown and is disarmed again.
    #[arg(long)]
    exit_on_disarm: bool,
    /// Physics step, seconds.
    #[arg(long, value_name = "S", default_value_t = d().dt)]
    dt: f64,
    /// Start position on the ground, wall frame X,Y,D metres; the ground is at Y.
    #[arg(
        long,
        value_name = "X,Y,D",
        default_value = args::list(&d().start),
        allow_hyphen_values = true,
        value_parser = args::Numbers::<3>
    )]
    start: [f64; 3],
    /// Mean wind, m/s: X,Y,D in the wall frame, or one number along x.
    #[arg(long, value_name = "MEAN", default_value = args::list(&d().wind), allow_hyphen_values = true, value_parser = flags::wind)]
    wind: [f64; 3],
    /// Gust standard deviation, m/s (vertical gusts are half).
    #[arg(long, value_name = "STD", default_value_t = d().gust)]
    gust: f64,
    /// Gust correlation time, seconds.
    #[arg(long, value_name = "S", default_value_t = d().gust_time)]
    gust_time: f64,
    /// Take-off mass, kg.
    #[arg(long, value_name = "KG", default_value_t = d().airframe.mass)]
    mass: f64,
    /// Attitude time constant of the airframe, seconds.
    #[arg(long, value_name = "S", default_value_t = d().airframe.att_tau)]
    att_tau: f64,
    /// Battery capacity, Ah.
    #[arg(long, value_name = "AH", default_value_t = d().battery_ah)]
    battery_ah: f64,
    /// Battery cells in series.
    #[arg(long, value_name = "N", default_value_t = d().battery_cells)]
    cells: u32,
    /// Electrical power to hover, W.
    #[arg(long, value_name = "W", default_value_t = d().hover_power)]
    hover_power: f64,
    /// Paint in the can, grams.
    #[arg(long, value_name = "G", default_value_t = d().paint_g)]
    paint_g: f64,
    /// Paint flow while spraying, g/s.
    #[arg(long, value_name = "G/S", default_value_t = d().flow)]
    flow: f64,
    /// The can's colour, #rrggbb.
    #[arg(long, value_name = "#RRGGBB", default_value_t = d().color)]
    color: Color,
    /// The valve unit's latency, seconds: S sets it, MIN,MAX draws it once per run from the seed
    /// (servo travel and paint onset; the mean delay from the servo output to paint on the wall).
    #[arg(long, value_name = "S|MIN,MAX", default_value = args::list(&[d().valve_latency.0, d().valve_latency.1]), value_parser = flags::latency)]
    valve_latency: [f64; 2],
    /// Each valve event's own variation beyond the 50 Hz PWM frame (+-10 ms), standard
    /// deviation in seconds (cut at 2 sigma).
    #[arg(long, value_name = "S", default_value_t = d().valve_jitter)]
    valve_jitter: f64,
    /// Nozzle offset from the centre of mass, body frame FORWARD,RIGHT,UP metres.
    #[arg(
        long,
        value_name = "F,R,U",
        default_value = args::list(&d().nozzle.offset),
        allow_hyphen_values = true,
        value_parser = args::Numbers::<3>
    )]
    nozzle: [f64; 3],
    /// The cap on the can: thin (a round cone: 4 cm at the 7.5 cm standoff) or wide (the flat
    /// vertical fan: a 10 cm bar, 6 mm thick, at 7.5 cm). docs/rig.md.
    #[arg(long, value_name = "CAP", default_value_t = d().nozzle.cap, value_parser = args::cap)]
    cap: muralist::doc::Cap,
    /// Servo output that drives the valve, 7-16.
    #[arg(long, value_name = "N", default_value_t = d().spray_servo)]
    spray_servo: u8,
    /// PWM that presses the valve, µs.
    #[arg(long, value_name = "US", default_value_t = d().pwm_pressed)]
    pwm_pressed: u16,
    /// PWM that releases the valve, µs.
    #[arg(long, value_name = "US", default_value_t = d().pwm_released)]
    pwm_released: u16,
    /// Boot to armable, seconds, as ArduPilot: BOOT status until "ArduPilot Ready" (8%, at most
    /// 3 s), GPS fix at 22/45, EKF using it at 41/45, armable at the end. A sim convenience when
    /// shortened; a client should wait for the vehicle instead (or see --uptime).
    #[arg(long, value_name = "S", default_value_t = d().boot_time, alias = "ekf-settle")]
    boot_time: f64,
    /// Start the run this many simulated seconds after the autopilot powered up (simulated at
    /// once, before listening), as when a crew connects to a drone that has been on for a while:
    /// --uptime 60 skips the boot wait without changing how the autopilot behaves.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    uptime: f64,
    /// Stream SYS_STATUS, ATTITUDE, LOCAL_POSITION_NED, SERVO_OUTPUT_RAW, RC_CHANNELS,
    /// DISTANCE_SENSOR and BATTERY_STATUS without being asked (a sim convenience: ArduPilot sends
    /// only HEARTBEAT, STATUSTEXT and TIMESYNC until a client asks).
    #[arg(long)]
    unasked_streams: bool,
    /// Set an autopilot parameter at boot, NAME=VALUE (ArduPilot's units; docs/ardupilot.md
    /// lists them). Repeatable.
    #[arg(long, value_name = "NAME=VALUE")]
    param: Vec<String>,
    /// Where the wall frame's origin is in the autopilot's local NED frame, N,E,D metres.
    #[arg(
        long,
        value_name = "N,E,D",
        default_value = args::list(&d().frame.origin),
        allow_hyphen_values = true,
        value_parser = args::Numbers::<3>
    )]
    wall_origin: [f64; 3],
    /// NED heading of the wall's x axis, degrees (0: x points north, flight.md's frame).
    #[arg(long, value_name = "DEG", default_value_t = d().frame.x_heading.to_degrees(), allow_hyphen_values = true)]
    wall_heading: f64,
    /// A fault `KIND@T[:DURATION[:SIZE]]` (seconds; a gust's SIZE in m/s towards the wall, 6 when
    /// not given): rc-takeover, link-loss, position-loss, battery-sag, paint-out, gust. Repeatable.
    #[arg(long, value_name = "KIND@T[:DUR[:SIZE]]")]
    fault: Vec<String>,
    /// Write the painted wall as a PNG to FILE.
    #[arg(long, value_name = "FILE")]
    wall_png: Option<PathBuf>,
    /// Resolution of --wall-png, pixels per metre.
    #[arg(long, value_name = "N", default_value_t = 200.0)]
    px_per_m: f64,
    /// Part of the wall in --wall-png, X0,Y0,X1,Y1 metres (default: --plan's paths, else the paint,
    /// with 0.25 m all round).
    #[arg(long, value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true, value_parser = args::Numbers::<4>)]
    wall_bounds: Option<[f64; 4]>,
    /// A path document whose wall colour and extent frame --wall-png.
    #[arg(long, value_name = "FILE")]
    plan: Option<PathBuf>,
    /// Write the paint log (JSON Lines: t, x, y, width, color) to FILE.
    #[arg(long, value_name = "FILE")]
    paint_log: Option<PathBuf>,
    /// Paint log samples per second while paint lands.
    #[arg(long, value_name = "HZ", default_value_t = d().paint_rate)]
    paint_rate: f64,
    /// Write the true trajectory (JSON Lines) to FILE.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Trace samples per second.
    #[arg(long, value_name = "HZ", default_value_t = d().trace_rate)]
    trace_rate: f64,
    /// Write the exit summary as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    summary_json: Option<PathBuf>,
    #[command(flatten)]
    sensors: muralist::sim::devices::SensorArgs,
}

fn config(args: &Args) -> Result<Config> {
    let (s, w, l, n, color, cap) = (
        args.start,
        args.wind,
        args.valve_latency,
        args.nozzle,
        args.color,
        args.cap,
    );
    let o = args.wall_origin;
    if !args.wall_heading.is_finite() {
        return Err(Error::Usage("--wall-heading must be a number of degrees".into()));
    }
    let heading = args.wall_heading.to_radians();
    let faults = args
        .fault
        .iter()
        .map(|f| Fault::parse(f))
        .collect::<Result<_>>()?;
    let d = Config::default();
    let c = Config {
        seed: args.seed,
        dt: args.dt,
        start: [s[0], s[1], s[2]],
        wind: [w[0], w[1], w[2]],
        gust: args.gust,
        gust_time: args.gust_time,
        airframe: Airframe {
            mass: args.mass,
            att_tau: args.att_tau,
            ..d.airframe
        },
        battery_ah: args.battery_ah,
        battery_cells: args.cells,
        hover_power: args.hover_power,
        paint_g: args.paint_g,
        flow: args.flow,
        color,
        valve_latency: (l[0], l[1]),
        valve_jitter: args.valve_jitter,
        nozzle: Nozzle {
            offset: [n[0], n[1], n[2]],
            cap,
            ..d.nozzle
        },
        spray_servo: args.spray_servo,
        pwm_pressed: args.pwm_pressed,
        pwm_released: args.pwm_released,
        boot_time: args.boot_time,
        unasked_streams: args.unasked_streams,
        params: args.param.clone(),
        frame: WallFrame::new([o[0], o[1], o[2]], heading),
        faults,
        paint_rate: args.paint_rate,
        trace_rate: args.trace_rate,
        ..d
    };
    c.check()?;
    Ok(c)
}

fn outputs(cli: &muralist::cli::Cli, args: &Args) -> Result<Outputs> {
    let mut out = Outputs {
        paint_log: args.paint_log.clone(),
        trace: args.trace.clone(),
        wall_png: args.wall_png.clone(),
        summary_json: args.summary_json.clone(),
        px_per_m: args.px_per_m,
        wall_bounds: None,
        plan: None,
    };
    out.wall_bounds = args.wall_bounds;
    out.check()?;
    if let Some(f) = &args.plan {
        out.plan = Some(cli.read_document_at(f)?);
    }
    Ok(out)
}

fn main() -> ExitCode {
    muralist::cli::main("sim", |cli| {
        let args: Args = cli.parse()?;
        let cfg = config(&args)?;
        cli.warn_all(&cfg.warnings());
        let opts = RunOptions {
            speedup: args.speedup,
            duration: args.duration,
            exit_on_disarm: args.exit_on_disarm,
        };
        opts.check()?;
        if !(args.uptime.is_finite() && args.uptime >= 0.0) {
            return Err(Error::Usage("--uptime must be >= 0".into()));
        }
        let address = listen_address(&args.listen, args.allow_remote)?;
        let out = outputs(cli, &args)?;
        let read = |p: &std::path::Path| -> Result<String> {
            String::from_utf8(cli.read_bytes(p)?)
                .map_err(|_| Error::invalid("", "not UTF-8 text").in_file(&p.display().to_string()))
        };
        let sensors = args.sensors.options(args.seed, &read)?;
        let link = Link::open(&address, 1, 1)?;
        let local = link
            .local_addr()
            .map_or(address.target.clone(), |a| a.to_string());
        let scheme = address.to_string();
        let scheme = scheme.split(':').next().unwrap_or("udpin");
        cli.note(format!("listening on {scheme}:{local}"));
        // The first SIGINT/SIGTERM ends the run cleanly (outputs written); a second one exits.
        let stop = cli.stop_flag();
        let mut sim = Sim::new(cfg);
        // The autopilot has been powered for --uptime seconds before anyone connects.
        sim.run_until(args.uptime);
        sim.take_outbox();
        let mut devices = match sensors {
            Some(o) => {
                let d = muralist::sim::devices::Devices::start(o, &sim, opts.speedup)?;
                cli.note(d.describe());
                Some(d)
            }
            None => None,
        };
        let ran = muralist::sim::run::run_with(&mut sim, &link, &opts, &stop, &mut |s| {
            if let Some(d) = devices.as_mut() {
                d.step(s);
            }
        })?;
        link.close();
        if let Some(s) = ran.slips_said() {
            cli.note(s);
        }
        if let Some(d) = &devices {
            cli.note(d.summary());
        }
        sim.end_stroke();
        muralist::sim::outputs::write(&out, &sim)?;
        for line in sim.summary().to_string().lines() {
            cli.note(line);
        }
        match (ran.stop, &sim.crash) {
            (Stop::Crash, Some(c)) => Err(Error::Runtime(c.to_string())),
            _ => Ok(()),
        }
    })
}
