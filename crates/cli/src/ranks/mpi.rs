//! The ranks of an MPI job (feature `mpi`), through rsmpi: broadcasts and
//! all-reduces are MPI collectives, gathers and scatters to and from rank 0
//! are point-to-point messages in chunks of at most 1 GiB (MPI counts are
//! C ints: a block's checkpoint may exceed 2 GiB).

use granular_studies::exec::group::{Channel, Group};
use mpi::collective::SystemOperation;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Threading;
use std::cell::Cell;

/// The largest message of a gather or scatter.
const CHUNK: usize = 1 << 30;

/// The tag of the gathers and scatters (messages between two ranks with
/// one tag arrive in the order they were sent).
const TAG: i32 = 14;

/// The MPI job this process belongs to: MPI is initialised by
/// [`MpiGroup::init`] and finalised when it is dropped.
pub struct MpiGroup {
    world: SimpleCommunicator,
    bytes: Cell<[u64; 5]>,
    // last: finalises MPI after the communicator is gone
    _universe: Universe,
}

impl MpiGroup {
    /// Initialises MPI (the main thread calls MPI, rayon's workers do not)
    /// and makes a panic on any thread abort the whole job instead of
    /// leaving the other ranks waiting.
    pub fn init() -> anyhow::Result<Self> {
        let (universe, _) = mpi::initialize_with_threading(Threading::Funneled)
            .ok_or_else(|| anyhow::anyhow!("MPI is initialised already"))?;
        let world = universe.world();
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            default(info);
            SimpleCommunicator::world().abort(101);
        }));
        Ok(Self {
            world,
            bytes: Cell::new([0; 5]),
            _universe: universe,
        })
    }

    fn count(&self, ch: Channel, n: usize) {
        let mut b = self.bytes.get();
        b[ch.index()] += n as u64;
        self.bytes.set(b);
    }

    fn send(&self, to: usize, bytes: &[u8]) {
        let p = self.world.process_at_rank(to as i32);
        p.send_with_tag(&(bytes.len() as u64), TAG);
        for c in bytes.chunks(CHUNK) {
            p.send_with_tag(c, TAG);
        }
    }

    fn receive(&self, from: usize, ch: Channel) -> Vec<u8> {
        let p = self.world.process_at_rank(from as i32);
        let (len, _) = p.receive_with_tag::<u64>(TAG);
        let mut buf = vec![0u8; len as usize];
        for c in buf.chunks_mut(CHUNK) {
            p.receive_into_with_tag(c, TAG);
        }
        self.count(ch, 8 + buf.len());
        buf
    }

    fn all_reduce(&self, local: &[u64], op: SystemOperation, ch: Channel) -> Vec<u64> {
        let mut out = vec![0u64; local.len()];
        self.world.all_reduce_into(local, &mut out[..], op);
        self.count(ch, 8 * out.len());
        out
    }
}

impl Group for MpiGroup {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    fn size(&self) -> usize {
        self.world.size() as usize
    }

    fn broadcast_bytes(&self, mut bytes: Vec<u8>, ch: Channel) -> Vec<u8> {
        let root = self.world.process_at_rank(0);
        let mut len = bytes.len() as u64;
        root.broadcast_into(&mut len);
        if !self.is_root() {
            bytes = vec![0u8; len as usize];
            self.count(ch, 8 + bytes.len());
        }
        for c in bytes.chunks_mut(CHUNK) {
            root.broadcast_into(c);
        }
        bytes
    }

    fn gather_bytes(&self, bytes: Vec<u8>, ch: Channel) -> Option<Vec<Vec<u8>>> {
        if !self.is_root() {
            self.send(0, &bytes);
            return None;
        }
        let mut all = vec![bytes];
        all.extend((1..self.size()).map(|r| self.receive(r, ch)));
        Some(all)
    }

    fn scatter_bytes(&self, parts: Option<Vec<Vec<u8>>>, ch: Channel) -> Vec<u8> {
        if !self.is_root() {
            return self.receive(0, ch);
        }
        let mut parts = parts.unwrap_or_default().into_iter();
        let mine = parts.next().unwrap_or_default();
        for r in 1..self.size() {
            self.send(r, &parts.next().unwrap_or_default());
        }
        mine
    }

    fn max_u64(&self, local: &[u64], ch: Channel) -> Vec<u64> {
        self.all_reduce(local, SystemOperation::max(), ch)
    }

    fn sum_u64(&self, local: &[u64], ch: Channel) -> Vec<u64> {
        self.all_reduce(local, SystemOperation::sum(), ch)
    }

    fn bytes(&self) -> [u64; 5] {
        self.bytes.get()
    }

    fn abort(&self, code: u8) -> ! {
        self.world.abort(code.into())
    }
}
