//! A recording's camera images, rendered and encoded on their own thread.
//!
//! A camera frame is the recording's one expensive item (a render, a colour image and
//! three encoded images, a few milliseconds), due a few times a second. The simulation
//! thread takes a [`Snapshot`] of what the camera sees (shared shapes, a few µs) and
//! hands it over; the worker renders it and logs it at the tick it was taken. The
//! recording holds the same images as if they were logged inline.

use std::sync::mpsc::{sync_channel, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;

use vinebench_sim::sensors::camera::{colour_image, Frame, PinholeCamera, Snapshot};

use crate::recorder::rr;

/// Frames waiting for the worker before the simulation waits for it (bounds memory).
const QUEUE_FRAMES: usize = 8;

/// One camera frame to render and log.
pub(crate) struct FrameJob {
    /// The recording's `tick` and `sim_time` when it was taken.
    pub tick: i64,
    /// See `tick`, s.
    pub time_s: f64,
    /// Entity of the camera's image (`world/<camera>/image`).
    pub image_entity: String,
    /// The camera.
    pub camera: Arc<PinholeCamera>,
    /// What it sees.
    pub snapshot: Snapshot,
    /// Whether the colour image is due too (the render is then shaded).
    pub colour: bool,
}

/// The worker and the queue to it.
pub(crate) struct CameraFrames {
    queue: Option<SyncSender<FrameJob>>,
    worker: Option<JoinHandle<Result<(), String>>>,
}

impl CameraFrames {
    /// Starts the worker, logging to `rec`.
    pub fn start(rec: rr::RecordingStream) -> std::io::Result<Self> {
        let (queue, jobs) = sync_channel::<FrameJob>(QUEUE_FRAMES);
        let worker = std::thread::Builder::new()
            .name("camera frames".into())
            .spawn(move || {
                for job in jobs {
                    log_frame(&rec, &job).map_err(|e| e.to_string())?;
                }
                Ok(())
            })?;
        Ok(Self {
            queue: Some(queue),
            worker: Some(worker),
        })
    }

    /// Queues a frame (waits while the queue is full). Returns the worker's error once
    /// it has stopped on one.
    pub fn submit(&mut self, job: FrameJob) -> Result<(), String> {
        let sent = self.queue.as_ref().is_some_and(|q| q.send(job).is_ok());
        if sent {
            Ok(())
        } else {
            // The worker has gone: it stopped on an error, which `finish` reports.
            self.finish()
        }
    }

    /// Waits for every queued frame to be logged.
    pub fn finish(&mut self) -> Result<(), String> {
        self.queue = None;
        match self.worker.take().map(JoinHandle::join) {
            None => Ok(()),
            Some(Ok(result)) => result,
            Some(Err(_)) => Err("the camera frame worker panicked".into()),
        }
    }
}

impl Drop for CameraFrames {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

fn log_frame(rec: &rr::RecordingStream, job: &FrameJob) -> Result<(), rr::RecordingStreamError> {
    rec.set_time_sequence("tick", job.tick);
    rec.set_duration_secs("sim_time", job.time_s);
    let frame = job.camera.render_snapshot(&job.snapshot, job.colour);
    let size = [frame.width as u32, frame.height as u32];
    let base = &job.image_entity;
    if job.colour {
        rec.log(
            format!("{base}/colour"),
            &rr::Image::from_rgb24(colour_image(&frame), size),
        )?;
    }
    log_depth_and_segmentation(rec, base, &frame, size)
}

fn log_depth_and_segmentation(
    rec: &rr::RecordingStream,
    base: &str,
    frame: &Frame,
    size: [u32; 2],
) -> Result<(), rr::RecordingStreamError> {
    let depth = le_bytes(&frame.depth_m, |d| d.to_le_bytes());
    rec.log(
        format!("{base}/depth"),
        &rr::DepthImage::from_data_type_and_bytes(depth, size, rr::ChannelDatatype::F32)
            .with_meter(1.0),
    )?;
    // The class is the low byte (the instance, in the high byte, is not shown): one
    // byte per pixel, half of what u16 pixels cost to batch, compress and write.
    let seg: Vec<u8> = frame
        .segmentation
        .iter()
        .map(|s| (s & 0xff) as u8)
        .collect();
    rec.log(
        format!("{base}/segmentation"),
        &rr::SegmentationImage::new(
            seg,
            rr::components::ImageFormat::segmentation(size, rr::ChannelDatatype::U8),
        ),
    )
}

/// An image's pixels as the little-endian bytes Rerun takes.
fn le_bytes<T: Copy, const N: usize>(pixels: &[T], bytes: impl Fn(T) -> [u8; N]) -> Vec<u8> {
    let mut out = vec![0u8; pixels.len() * N];
    for (&p, chunk) in pixels.iter().zip(out.chunks_exact_mut(N)) {
        chunk.copy_from_slice(&bytes(p));
    }
    out
}
