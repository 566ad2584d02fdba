//! `hsfm feed`: a bag's inputs played live ([`hsfm::node::feed::feed`]) over DDS, or with
//! pointmaps and images over iceoryx2, and its summary on stderr.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use crate::outcome::{Error, Outcome};

/// `hsfm feed`'s arguments.
#[derive(Debug, Args)]
pub struct FeedArgs {
    /// Input bag.
    #[arg(value_name = "IN.mcap")]
    input: PathBuf,
    /// Transport of pointmaps and images: dds, or iceoryx2 (shared memory; keypoints stay on
    /// DDS; run the node with -p pointmaps.transport:=iceoryx2).
    #[arg(long, value_enum, default_value_t = Transport::Dds)]
    transport: Transport,
    /// Playback speed relative to the recording.
    #[arg(long, value_name = "R", default_value_t = 1.0)]
    rate: f64,
    /// Wait up to this long for a subscriber on every input topic before playing, seconds.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    wait: f64,
    /// QoS of keypoints and images (the node's qos.inputs).
    #[arg(long, value_name = "QOS", default_value = "sensor_data", value_parser = ["sensor_data", "reliable"])]
    qos_inputs: String,
    /// QoS of pointmaps (the node's qos.pointmaps).
    #[arg(long, value_name = "QOS", default_value = "reliable", value_parser = ["sensor_data", "reliable"])]
    qos_pointmaps: String,
    /// With --transport iceoryx2: the pointmaps service per camera, {camera} = the id (the
    /// node's iceoryx2.pointmaps_service).
    #[arg(
        long,
        value_name = "SERVICE",
        default_value = "hsfm/{camera}/pointmaps"
    )]
    pointmaps_service: String,
    /// With --transport iceoryx2: the images service per camera (the node's
    /// iceoryx2.images_service).
    #[arg(long, value_name = "SERVICE", default_value = "hsfm/{camera}/image")]
    images_service: String,
    /// With --transport iceoryx2: images over iceoryx2 too, else over DDS (the node's
    /// iceoryx2.images).
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set)]
    iceoryx2_images: bool,
    /// DDS pacing, MB/s: after a message of n MB the next waits n / this many seconds (0:
    /// unpaced); a frame's 4.7 MB pointmap pairs sent back to back overflow a loopback
    /// receiver's socket buffer and are lost to repairs.
    #[arg(long, value_name = "MB_PER_S", default_value_t = 400.0)]
    dds_mb_per_s: f64,
}

/// Transport of `hsfm feed`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Transport {
    /// Everything over DDS.
    Dds,
    /// Pointmaps (and images) over iceoryx2 shared memory, keypoints over DDS.
    Iceoryx2,
}

/// Runs `hsfm feed`.
pub fn run(args: &FeedArgs) -> Result<Outcome, Error> {
    let qos = |s: &str| match s {
        "reliable" => hsfm::node::params::QosChoice::Reliable,
        _ => hsfm::node::params::QosChoice::SensorData,
    };
    let options = hsfm::node::feed::FeedOptions {
        rate: args.rate,
        wait_s: args.wait,
        qos_inputs: qos(&args.qos_inputs),
        qos_pointmaps: qos(&args.qos_pointmaps),
        iceoryx2: (args.transport == Transport::Iceoryx2).then(|| hsfm::node::feed::Iceoryx2Feed {
            pointmaps_service: args.pointmaps_service.clone(),
            images_service: args.images_service.clone(),
            images: args.iceoryx2_images,
        }),
        dds_bytes_per_s: args.dds_mb_per_s * 1e6,
        ..Default::default()
    };
    let summary = hsfm::node::feed::feed(&args.input, &options)?;
    eprint!("{summary}");
    Ok(Outcome::Done)
}
