//! iceoryx2 publisher, subscriber and the node's ingestion thread.
//!
//! Every stream is an iceoryx2 publish–subscribe service with a dynamic `[u8]` slice payload
//! (the [`super::layout`] bytes) plus an event service of the same name: the publisher
//! notifies after each sample, the subscriber side sleeps on a WaitSet of the event listeners.
//!
//! - Pointmap services: initial slice length of a 512×288 pair ([`PAIR_512X288_LEN`] ≈
//!   4.72 MB), growing by powers of two for larger pairs; subscriber buffer 16 samples (the
//!   pairs of one camera arrive together: up to 15 in a 16-camera rig), oldest overwritten
//!   when full.
//! - Image services: initial slice length 1 MiB, growing by powers of two; buffer 5 samples
//!   (as the sensor-data QoS of the DDS image topics: keep last 5).
//! - The iceoryx2 user header (`u64`) carries the send time, ns since the epoch: the node
//!   orders samples against DDS messages by it, as by DDS source timestamps.
//! - At most 2 publishers and 2 subscribers per service, so the shared memory each publisher
//!   maps stays bounded (about (2 × (buffer + 2) + 2) × slice length).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender};
use std::sync::Arc;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use super::layout::{decode_input, Encodable, ShmKind};
use super::ShmError;
use crate::msgs::hsfm_msgs::PairPointmap;
use crate::msgs::sensor_msgs::Image;
use crate::pipeline::InputMessage;

type Ipc = ipc::Service;
/// A stream's publish–subscribe and event services.
type Services = (PubSubFactory<Ipc, [u8], u64>, EventFactory<Ipc>);

/// Payload bytes of a 512×288 pair pointmap with camera ids and frame id of up to 40 bytes.
pub const PAIR_512X288_LEN: usize = 512 * 288 * 32 + 64 + 40 * 3;
const IMAGE_INITIAL_LEN: usize = 1 << 20;

fn iox_err(service: &str, what: &str, e: impl std::fmt::Debug) -> ShmError {
    ShmError::Iceoryx2 {
        service: service.to_string(),
        what: what.to_string(),
        reason: format!("{e:?}"),
    }
}

/// Checks an iceoryx2 service name.
pub fn service_name(name: &str) -> Result<ServiceName, ShmError> {
    ServiceName::new(name).map_err(|e| ShmError::ServiceName {
        name: name.to_string(),
        reason: format!(
            "{e:?} (iceoryx2 service names are 1 to {} bytes and do not start with iox2://)",
            ServiceName::max_len()
        ),
    })
}

/// An iceoryx2 node of this process that leaves SIGINT / SIGTERM to hsfm.
pub fn node() -> Result<iceoryx2::node::Node<Ipc>, ShmError> {
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| iox_err("-", "creating the iceoryx2 node", e))
}

fn buffer_size(kind: ShmKind) -> usize {
    match kind {
        ShmKind::Pointmap => 16,
        ShmKind::Image => 5,
    }
}

/// Opens (or creates) the publish–subscribe and event services of `name`; both sides ask for
/// the same settings, so either may come first.
fn open(node: &iceoryx2::node::Node<Ipc>, name: &str, kind: ShmKind) -> Result<Services, ShmError> {
    let sn = service_name(name)?;
    let pubsub = node
        .service_builder(&sn)
        .publish_subscribe::<[u8]>()
        .user_header::<u64>()
        .max_publishers(2)
        .max_subscribers(2)
        .subscriber_max_buffer_size(buffer_size(kind))
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| iox_err(name, "opening the publish-subscribe service", e))?;
    let event = node
        .service_builder(&sn)
        .event()
        .max_notifiers(4)
        .max_listeners(4)
        .open_or_create()
        .map_err(|e| iox_err(name, "opening the event service", e))?;
    Ok((pubsub, event))
}

/// Publishes payloads on one service and notifies its listeners.
pub struct ShmPublisher {
    service: String,
    kind: ShmKind,
    pubsub: PubSubFactory<Ipc, [u8], u64>,
    publisher: Publisher<Ipc, [u8], u64>,
    notifier: Notifier<Ipc>,
    _event: EventFactory<Ipc>,
}

impl std::fmt::Debug for ShmPublisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShmPublisher")
            .field("service", &self.service)
            .field("kind", &self.kind)
            .finish()
    }
}

impl ShmPublisher {
    /// A publisher of `kind` payloads on service `service`.
    pub fn new(
        node: &iceoryx2::node::Node<Ipc>,
        service: &str,
        kind: ShmKind,
    ) -> Result<Self, ShmError> {
        let (pubsub, event) = open(node, service, kind)?;
        let initial = match kind {
            ShmKind::Pointmap => PAIR_512X288_LEN,
            ShmKind::Image => IMAGE_INITIAL_LEN,
        };
        let publisher = pubsub
            .publisher_builder()
            .initial_max_slice_len(initial)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(2)
            .create()
            .map_err(|e| iox_err(service, "creating the publisher", e))?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| iox_err(service, "creating the notifier", e))?;
        Ok(Self {
            service: service.to_string(),
            kind,
            pubsub,
            publisher,
            notifier,
            _event: event,
        })
    }

    /// The iceoryx2 service name this publisher sends on.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Subscribers connected to the service now.
    pub fn subscribers(&self) -> usize {
        self.pubsub.dynamic_config().number_of_subscribers()
    }

    /// Encodes `m` straight into a loaned shared-memory sample and sends it; returns its bytes.
    pub fn publish_pointmap(&self, m: &PairPointmap) -> Result<usize, ShmError> {
        self.publish(Encodable::Pointmap(m))
    }

    /// Sends camera `camera_id`'s image; returns its bytes.
    pub fn publish_image(&self, camera_id: &str, m: &Image) -> Result<usize, ShmError> {
        self.publish(Encodable::Image(camera_id, m))
    }

    /// Sends arbitrary bytes (a foreign or damaged payload: tests, tools).
    pub fn publish_raw(&self, bytes: &[u8]) -> Result<usize, ShmError> {
        let mut sample = self
            .publisher
            .loan_slice_uninit(bytes.len())
            .map_err(|e| iox_err(&self.service, "loaning a sample", e))?;
        *sample.user_header_mut() = send_time();
        let sample = sample.write_from_slice(bytes);
        sample
            .send()
            .map_err(|e| iox_err(&self.service, "sending a sample", e))?;
        self.notify()?;
        Ok(bytes.len())
    }

    fn notify(&self) -> Result<(), ShmError> {
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|e| iox_err(&self.service, "notifying the listeners", e))
    }

    fn publish(&self, m: Encodable<'_>) -> Result<usize, ShmError> {
        let len = m.len()?;
        let mut sample = self.publisher.loan_slice_uninit(len).map_err(|e| {
            iox_err(
                &self.service,
                &format!("loaning a sample of {len} bytes"),
                e,
            )
        })?;
        if !m.write_uninit(sample.payload_mut())? {
            return Err(iox_err(
                &self.service,
                "writing the loaned sample",
                format!(
                    "loaned {} bytes for a {len}-byte payload",
                    sample.payload_mut().len()
                ),
            ));
        }
        *sample.user_header_mut() = send_time();
        // SAFETY: `write_uninit` returned true: it wrote every byte of the loaned slice.
        let sample = unsafe { sample.assume_init() };
        sample
            .send()
            .map_err(|e| iox_err(&self.service, "sending a sample", e))?;
        self.notify()?;
        Ok(len)
    }
}

/// One stream the node takes over iceoryx2.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShmStream {
    /// The iceoryx2 service name.
    pub service: String,
    /// The topic [`crate::pipeline::Ingest`] knows the stream by (`/<cam>/pointmaps`).
    pub topic: String,
    /// What the stream carries.
    pub kind: ShmKind,
    /// The camera the stream belongs to.
    pub camera: String,
}

/// One received payload, decoded (or the reason it was refused).
#[derive(Debug)]
pub struct ShmSample {
    /// The topic [`crate::pipeline::Ingest`] knows the stream by.
    pub topic: String,
    /// The iceoryx2 service it came on.
    pub service: String,
    /// Wall-clock send time from the sample's user header (the receive time when absent), ns
    /// since the epoch.
    pub sent_ns: i64,
    /// The decoded message, or why the payload was refused.
    pub message: Result<InputMessage, ShmError>,
}

struct ShmSubscriber {
    stream: ShmStream,
    subscriber: Subscriber<Ipc, [u8], u64>,
    listener: Listener<Ipc>,
    _pubsub: PubSubFactory<Ipc, [u8], u64>,
    _event: EventFactory<Ipc>,
}

impl ShmSubscriber {
    fn new(node: &iceoryx2::node::Node<Ipc>, stream: ShmStream) -> Result<Self, ShmError> {
        let (pubsub, event) = open(node, &stream.service, stream.kind)?;
        let subscriber = pubsub
            .subscriber_builder()
            .buffer_size(buffer_size(stream.kind))
            .create()
            .map_err(|e| iox_err(&stream.service, "creating the subscriber", e))?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| iox_err(&stream.service, "creating the listener", e))?;
        Ok(Self {
            stream,
            subscriber,
            listener,
            _pubsub: pubsub,
            _event: event,
        })
    }

    /// Every sample waiting, decoded; stops at the first receive error (reported as a sample).
    fn drain(&self, out: &mut dyn FnMut(ShmSample) -> bool) -> bool {
        let _ = self.listener.try_wait(|_| {});
        loop {
            let (message, sent) = match self.subscriber.receive() {
                Ok(Some(sample)) => (
                    decode_input(
                        sample.payload(),
                        &self.stream.service,
                        self.stream.kind,
                        &self.stream.camera,
                    ),
                    i64::try_from(*sample.user_header()).ok().filter(|t| *t > 0),
                ),
                Ok(None) => return true,
                Err(e) => (
                    Err(iox_err(&self.stream.service, "receiving a sample", e)),
                    None,
                ),
            };
            let failed = message.is_err();
            let s = ShmSample {
                topic: self.stream.topic.clone(),
                service: self.stream.service.clone(),
                sent_ns: sent.unwrap_or_else(now_ns),
                message,
            };
            if !out(s) {
                return false;
            }
            if failed && !matches!(self.subscriber.has_samples(), Ok(true)) {
                return true;
            }
        }
    }
}

fn send_time() -> u64 {
    u64::try_from(now_ns()).unwrap_or(0)
}

fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}

/// The running ingestion thread: decoded samples arrive on [`Ingestion::try_recv`]; dropping it
/// stops the thread.
pub struct Ingestion {
    rx: Receiver<ShmSample>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<Result<(), ShmError>>>,
}

impl std::fmt::Debug for Ingestion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ingestion").finish_non_exhaustive()
    }
}

impl Ingestion {
    /// The next decoded sample, if one is waiting.
    pub fn try_recv(&self) -> Option<ShmSample> {
        self.rx.try_recv().ok()
    }

    /// Whether the thread ended (an iceoryx2 failure; [`Ingestion::stop`] says which).
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }

    /// Stops the thread and returns how it ended.
    pub fn stop(mut self) -> Result<(), ShmError> {
        self.join()
    }

    fn join(&mut self) -> Result<(), ShmError> {
        self.stop.store(true, Ordering::SeqCst);
        match self.thread.take() {
            Some(t) => t.join().unwrap_or_else(|_| {
                Err(iox_err("-", "the ingestion thread", "panicked".to_string()))
            }),
            None => Ok(()),
        }
    }
}

impl Drop for Ingestion {
    fn drop(&mut self) {
        let _ = self.join();
    }
}

/// Starts the ingestion thread: it subscribes to every stream (returning once the
/// subscriptions exist, or with the first error), sleeps on a WaitSet of the streams' event
/// listeners, and after each wake-up decodes every waiting sample, sends it and calls `wake`
/// (the node's mio waker). It also wakes every `idle` to check whether it should stop.
pub fn spawn_ingestion(
    streams: Vec<ShmStream>,
    wake: Box<dyn Fn() + Send>,
    idle: Duration,
) -> Result<Ingestion, ShmError> {
    let (tx, rx) = std::sync::mpsc::channel();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), ShmError>>();
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = Arc::clone(&stop);
    let thread = std::thread::Builder::new()
        .name("hsfm-iceoryx2".into())
        .spawn(move || ingestion_loop(streams, tx, ready_tx, wake, &stop2, idle))
        .map_err(|e| iox_err("-", "starting the ingestion thread", e))?;
    let mut ingestion = Ingestion {
        rx,
        stop,
        thread: Some(thread),
    };
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(ingestion),
        Ok(Err(e)) => {
            let _ = ingestion.join();
            Err(e)
        }
        Err(_) => Err(ingestion
            .join()
            .err()
            .unwrap_or_else(|| iox_err("-", "the ingestion thread", "ended during set-up"))),
    }
}

fn ingestion_loop(
    streams: Vec<ShmStream>,
    tx: Sender<ShmSample>,
    ready: Sender<Result<(), ShmError>>,
    wake: Box<dyn Fn() + Send>,
    stop: &AtomicBool,
    idle: Duration,
) -> Result<(), ShmError> {
    let setup = || -> Result<_, ShmError> {
        let node = node()?;
        let subs = streams
            .into_iter()
            .map(|s| ShmSubscriber::new(&node, s))
            .collect::<Result<Vec<_>, _>>()?;
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| iox_err("-", "creating the WaitSet", e))?;
        Ok((node, subs, waitset))
    };
    let (_node, subs, waitset) = match setup() {
        Ok(v) => v,
        Err(e) => {
            let _ = ready.send(Err(e.clone()));
            return Err(e);
        }
    };
    let mut guards = Vec::with_capacity(subs.len());
    for s in &subs {
        match waitset.attach_notification(&s.listener) {
            Ok(g) => guards.push(g),
            Err(e) => {
                let e = iox_err(
                    &s.stream.service,
                    "attaching the listener to the WaitSet",
                    e,
                );
                let _ = ready.send(Err(e.clone()));
                return Err(e);
            }
        }
    }
    let _ = ready.send(Ok(()));
    while !stop.load(Ordering::SeqCst) {
        // Sleeps until a listener fires or `idle` passes; the samples are drained below.
        if let Err(e) =
            waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, idle)
        {
            return Err(iox_err("-", "waiting on the WaitSet", e));
        }
        let mut sent = 0usize;
        let mut open = true;
        for s in &subs {
            open &= s.drain(&mut |sample| {
                sent += 1;
                tx.send(sample).is_ok()
            });
        }
        if sent > 0 {
            wake();
        }
        if !open {
            break;
        }
    }
    drop(guards);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicUsize;
    use std::time::Instant;

    static SEQ: AtomicUsize = AtomicUsize::new(0);

    fn unique(what: &str) -> String {
        format!(
            "hsfm_test_{}_{}/cam0/{what}",
            std::process::id(),
            SEQ.fetch_add(1, Ordering::SeqCst)
        )
    }

    #[test]
    fn a_pair_crosses_threads_and_the_waitset_wakes_for_it() {
        let service = unique("pointmaps");
        let (woke_tx, woke_rx) = std::sync::mpsc::channel::<()>();
        let woke_tx = std::sync::Mutex::new(woke_tx);
        // The idle wake-up is far longer than the test waits: only the event can wake it.
        let ingestion = spawn_ingestion(
            vec![ShmStream {
                service: service.clone(),
                topic: "/cam0/pointmaps".into(),
                kind: ShmKind::Pointmap,
                camera: "cam0".into(),
            }],
            Box::new(move || {
                let _ = woke_tx.lock().map(|t| t.send(()));
            }),
            Duration::from_secs(3),
        )
        .unwrap();
        let publisher_thread = {
            let service = service.clone();
            std::thread::spawn(move || {
                let node = node().unwrap();
                let p = ShmPublisher::new(&node, &service, ShmKind::Pointmap).unwrap();
                let t0 = Instant::now();
                while p.subscribers() == 0 && t0.elapsed() < Duration::from_secs(5) {
                    std::thread::sleep(Duration::from_millis(5));
                }
                assert_eq!(p.subscribers(), 1);
                // Let the ingestion thread go to sleep on the WaitSet first.
                std::thread::sleep(Duration::from_millis(200));
                let m = super::super::layout::tests::pair(512, 288);
                let n = p.publish_pointmap(&m).unwrap();
                assert!(n >= super::super::layout::pair_payload_len(512, 288));
                let sent = Instant::now();
                p.publish_raw(b"NOTHSFM!garbage").unwrap();
                // Keep the publisher alive until the samples are taken.
                std::thread::sleep(Duration::from_millis(1500));
                (m, sent)
            })
        };
        woke_rx.recv_timeout(Duration::from_secs(10)).unwrap();
        let woke_at = Instant::now();
        let mut got = Vec::new();
        let t0 = Instant::now();
        while got.len() < 2 && t0.elapsed() < Duration::from_secs(2) {
            match ingestion.try_recv() {
                Some(s) => got.push(s),
                None => {
                    let _ = woke_rx.recv_timeout(Duration::from_millis(100));
                }
            }
        }
        let (m, sent) = publisher_thread.join().unwrap();
        assert!(
            woke_at.saturating_duration_since(sent) < Duration::from_secs(1),
            "woken by the event, not the 3 s idle timeout"
        );
        assert_eq!(got.len(), 2, "{got:?}");
        assert_eq!(got[0].topic, "/cam0/pointmaps");
        match &got[0].message {
            Ok(InputMessage::Pointmap(back)) => assert!(*back == m, "bytes differ"),
            other => panic!("{other:?}"),
        }
        match &got[1].message {
            Err(e @ ShmError::BadMagic { .. }) => {
                assert!(e.to_string().contains(&service), "{e}")
            }
            other => panic!("{other:?}"),
        }
        ingestion.stop().unwrap();
    }

    #[test]
    fn bad_service_names_are_refused() {
        assert!(matches!(
            service_name(""),
            Err(ShmError::ServiceName { .. })
        ));
        let e = service_name(&"x".repeat(300)).unwrap_err();
        assert!(e.to_string().contains("255"), "{e}");
        assert!(service_name("hsfm/cam0/pointmaps").is_ok());
    }
}
