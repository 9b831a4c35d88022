//! The replay buffer: stacks rebuilt from single frames match what `FrameStack` produced (also at
//! episode starts), the ring wraps around and drops the oldest transitions, terminated and
//! truncated stay apart, memory stays within the bound, and a saved buffer reads back equal.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rlrt_core::wrappers::{FrameStack, ObservationTransform};
use rlrt_core::Obs;
use rlrt_dqn::replay::{Frame, ReplayBuffer, StoredTransition};

const K: usize = 4;
const SIDE: usize = 3;

/// A frame whose every pixel encodes (episode, step), so a wrong frame is visible.
fn frame(episode: usize, step: usize) -> Obs {
    Obs::u8(
        &[SIDE, SIDE],
        vec![(episode * 50 + step) as u8; SIDE * SIDE],
    )
}

/// Episode `e` of `len` steps, pushed through `FrameStack(4)` and into `buf` as the agent does
/// (newest frame only); returns the transitions as the agent saw them.
fn push_episode(buf: &mut ReplayBuffer, e: usize, len: usize, end: End) -> Vec<StoredTransition> {
    let mut stack = FrameStack::new(K).unwrap();
    let mut obs = stack.reset(frame(e, 0)).unwrap();
    buf.begin_episode(Frame::newest(&obs, SIDE * SIDE)).unwrap();
    let mut seen = Vec::new();
    for t in 0..len {
        let next = stack.step(frame(e, t + 1)).unwrap();
        let last = t + 1 == len;
        let (terminated, truncated) = (
            last && end == End::Terminated,
            last && end == End::Truncated,
        );
        let (action, reward) = ((e + t) % 3, t as f32);
        buf.push(
            action,
            reward,
            reward + 0.5,
            Frame::newest(&next, SIDE * SIDE),
            terminated,
            truncated,
        )
        .unwrap();
        seen.push(StoredTransition {
            obs: obs.clone(),
            action,
            reward,
            shaped_reward: reward + 0.5,
            next_obs: next.clone(),
            terminated,
            truncated,
        });
        obs = next;
    }
    seen
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum End {
    Terminated,
    Truncated,
}

fn stored(buf: &ReplayBuffer) -> Vec<StoredTransition> {
    (0..buf.len()).map(|i| buf.get(i).unwrap()).collect()
}

#[test]
fn stacks_at_episode_starts_repeat_the_first_frame_and_never_cross_episodes() {
    let mut buf = ReplayBuffer::new(100, K, &[SIDE, SIDE], true).unwrap();
    let mut seen = push_episode(&mut buf, 1, 6, End::Terminated);
    seen.extend(push_episode(&mut buf, 2, 2, End::Truncated));
    seen.extend(push_episode(&mut buf, 3, 5, End::Terminated));
    assert_eq!(stored(&buf), seen);
    // Spelled out: the first stack of episode 2 is its first frame four times, with nothing of episode 1.
    let first_of_2 = &buf.get(6).unwrap().obs;
    assert_eq!(first_of_2.as_u8().unwrap(), &[100u8; K * SIDE * SIDE][..]);
    let second_of_2 = buf.get(7).unwrap().obs;
    let pixels: Vec<u8> = second_of_2
        .as_u8()
        .unwrap()
        .chunks(SIDE * SIDE)
        .map(|f| f[0])
        .collect();
    assert_eq!(pixels, vec![100, 100, 100, 101]);
}

#[test]
fn ring_wraps_around_and_keeps_the_newest_transitions() {
    let capacity = 10;
    let mut buf = ReplayBuffer::new(capacity, K, &[SIDE, SIDE], true).unwrap();
    let mut seen = Vec::new();
    for e in 0..7 {
        seen.extend(push_episode(
            &mut buf,
            e,
            3 + e % 4,
            if e % 2 == 0 {
                End::Terminated
            } else {
                End::Truncated
            },
        ));
    }
    assert!(seen.len() > 2 * capacity);
    assert_eq!(buf.len(), capacity);
    assert_eq!(buf.pushed(), seen.len() as u64);
    assert_eq!(stored(&buf), seen[seen.len() - capacity..]);
}

#[test]
fn very_short_episodes_drop_old_transitions_instead_of_corrupting_frames() {
    // Episodes of one step need two frames per transition: the frame ring (capacity + 4% + k + 1)
    // runs out first, and the oldest transitions go.
    let capacity = 50;
    let mut buf = ReplayBuffer::new(capacity, K, &[SIDE, SIDE], true).unwrap();
    let mut seen = Vec::new();
    for e in 0..200 {
        seen.extend(push_episode(&mut buf, e % 5, 1, End::Terminated));
    }
    assert!(
        buf.len() < capacity && buf.len() >= capacity / 2,
        "len {}",
        buf.len()
    );
    assert_eq!(stored(&buf), seen[seen.len() - buf.len()..]);
}

#[test]
fn terminated_and_truncated_are_kept_apart_and_only_terminated_stops_bootstrapping() {
    let mut buf = ReplayBuffer::new(100, K, &[SIDE, SIDE], true).unwrap();
    push_episode(&mut buf, 1, 3, End::Terminated);
    push_episode(&mut buf, 2, 4, End::Truncated);
    let flags: Vec<(bool, bool)> = stored(&buf)
        .iter()
        .map(|t| (t.terminated, t.truncated))
        .collect();
    assert_eq!(
        flags,
        vec![
            (false, false),
            (false, false),
            (true, false),
            (false, false),
            (false, false),
            (false, false),
            (false, true)
        ]
    );
    // Sampled batches carry `terminated` only; the truncated transition bootstraps from its true
    // last observation.
    let batch = buf.sample(500, &mut ChaCha8Rng::seed_from_u64(3));
    let obs_len = buf.obs_len();
    for i in 0..500 {
        let newest_next = batch.next_obs[(i + 1) * obs_len - 1];
        let newest = batch.obs[(i + 1) * obs_len - 1];
        let (episode_step_next, episode_step) = (
            (newest_next * 255.0).round() as u32,
            (newest * 255.0).round() as u32,
        );
        assert_eq!(
            episode_step_next,
            episode_step + 1,
            "next_obs is one frame after obs"
        );
        let terminal = episode_step_next == 50 + 3;
        assert_eq!(batch.terminated[i], terminal);
        assert_eq!(
            batch.rewards[i],
            (episode_step % 50) as f32 + 0.5,
            "batches carry the shaped reward"
        );
    }
    assert!(batch.terminated.iter().any(|&t| t) && batch.terminated.iter().any(|&t| !t));
}

#[test]
fn memory_for_96x96_grayscale_stacks_is_within_five_percent_of_one_frame_per_transition() {
    for n in [1_000, 10_000, 100_000] {
        let buf = ReplayBuffer::new(n, 4, &[96, 96], true).unwrap();
        let bound = 1.05 * n as f64 * 9216.0;
        assert!(
            (buf.memory_bytes() as f64) <= bound,
            "{n}: {} > {bound}",
            buf.memory_bytes()
        );
        // Against a naive buffer that stores obs and next_obs stacks: about 8× smaller.
        assert!(buf.memory_bytes() * 7 < n * 2 * 4 * 9216);
    }
}

#[test]
fn filled_buffer_allocates_no_more_than_its_estimate() {
    // Fill a buffer of 96×96 stacks past capacity and check what it holds on the heap.
    let n = 300;
    let mut buf = ReplayBuffer::new(n, 4, &[96, 96], true).unwrap();
    let mut stack = FrameStack::new(4).unwrap();
    let img = |v: usize| Obs::u8(&[96, 96], vec![v as u8; 9216]);
    for e in 0..5 {
        let obs = stack.reset(img(e)).unwrap();
        buf.begin_episode(Frame::newest(&obs, 9216)).unwrap();
        for t in 0..100 {
            let next = stack.step(img(e + t)).unwrap();
            buf.push(0, 1.0, 1.0, Frame::newest(&next, 9216), false, t == 99)
                .unwrap();
        }
    }
    assert_eq!(buf.len(), n);
    let mut bytes = Vec::new();
    buf.write_to(&mut bytes).unwrap();
    // The bound: 1.05 × N × 9216 plus a constant (k + 2 frames of slack in the ring, headers).
    let constant = 6.0 * 9216.0 + 1024.0;
    assert!(
        (bytes.len() as f64) <= 1.05 * n as f64 * 9216.0 + constant,
        "saved {} bytes",
        bytes.len()
    );
    assert!(bytes.len() <= buf.memory_bytes() + 1024);
}

#[test]
fn plain_vector_observations_are_stored_once_each() {
    let mut buf = ReplayBuffer::new(20, 1, &[4], false).unwrap();
    let v = |x: f32| Obs::f32(&[4], vec![x, -x, 2.0 * x, 0.25]);
    let o0 = v(0.0);
    buf.begin_episode(Frame::newest(&o0, 4)).unwrap();
    for t in 1..=5 {
        buf.push(1, 1.0, 2.0, Frame::newest(&v(t as f32), 4), t == 5, false)
            .unwrap();
    }
    for t in 0..5 {
        let s = buf.get(t).unwrap();
        assert_eq!(s.obs, v(t as f32));
        assert_eq!(s.next_obs, v(t as f32 + 1.0));
    }
}

#[test]
fn saved_buffer_reads_back_identical() {
    let mut buf = ReplayBuffer::new(25, K, &[SIDE, SIDE], true).unwrap();
    for e in 0..6 {
        push_episode(&mut buf, e, 4 + e, End::Truncated);
    }
    // An open episode too.
    let mut stack = FrameStack::new(K).unwrap();
    let obs = stack.reset(frame(9, 0)).unwrap();
    buf.begin_episode(Frame::newest(&obs, SIDE * SIDE)).unwrap();
    let mut bytes = Vec::new();
    buf.write_to(&mut bytes).unwrap();
    let back = ReplayBuffer::read_from(&mut bytes.as_slice()).unwrap();
    assert_eq!(back, buf);
    let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(5), ChaCha8Rng::seed_from_u64(5));
    assert_eq!(back.sample(64, &mut r1), buf.sample(64, &mut r2));
    assert!(
        ReplayBuffer::read_from(&mut &bytes[..bytes.len() - 1]).is_err(),
        "a truncated file is an error"
    );
}

#[test]
fn float_frames_round_trip_and_wrong_frames_are_errors() {
    let mut buf = ReplayBuffer::new(8, 2, &[3], false).unwrap();
    buf.begin_episode(Frame::F32(&[1.0, 2.0, 3.0])).unwrap();
    assert!(buf
        .push(0, 0.0, 0.0, Frame::F32(&[1.0]), false, false)
        .is_err());
    assert!(buf
        .push(0, 0.0, 0.0, Frame::U8(&[1, 2, 3]), false, false)
        .is_err());
    buf.push(0, 0.0, 0.0, Frame::F32(&[4.0, 5.0, 6.0]), true, false)
        .unwrap();
    assert!(
        buf.push(0, 0.0, 0.0, Frame::F32(&[4.0, 5.0, 6.0]), false, false)
            .is_err(),
        "push after the episode ended"
    );
    let t = buf.get(0).unwrap();
    assert_eq!(t.obs, Obs::f32(&[2, 3], vec![1.0, 2.0, 3.0, 1.0, 2.0, 3.0]));
    assert_eq!(
        t.next_obs,
        Obs::f32(&[2, 3], vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    );
    let mut bytes = Vec::new();
    buf.write_to(&mut bytes).unwrap();
    assert_eq!(ReplayBuffer::read_from(&mut bytes.as_slice()).unwrap(), buf);
}

/// A saved buffer of six truncated episodes and an open one, and its bytes.
fn saved() -> (ReplayBuffer, Vec<u8>) {
    let mut buf = ReplayBuffer::new(25, K, &[SIDE, SIDE], true).unwrap();
    for e in 0..6 {
        push_episode(&mut buf, e, 4 + e, End::Truncated);
    }
    let mut bytes = Vec::new();
    buf.write_to(&mut bytes).unwrap();
    (buf, bytes)
}

/// Replaces the trailing CRC-32 with the one of the (edited) contents, as a careful forger would.
fn reseal(bytes: &mut [u8]) {
    let n = bytes.len() - 4;
    let crc = crc32fast::hash(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

/// Byte offset of the `index`-th `u64` header field (after the 8-byte magic number).
fn header_field(index: usize) -> usize {
    8 + 8 * index
}

#[test]
fn a_flipped_byte_fails_the_checksum_and_a_resealed_bad_index_is_refused() {
    let (buf, bytes) = saved();
    let header = 8 + 8 * (12 + 2);
    let mut flipped = bytes.clone();
    flipped[header + 5] ^= 0x40;
    let e = ReplayBuffer::read_from(&mut flipped.as_slice()).unwrap_err();
    assert!(
        format!("{e:#}").contains("checksum does not match"),
        "{e:#}"
    );

    // The first live transition's frame index points past every written frame.
    let n_frame_bytes = u64::from_le_bytes(
        bytes[header_field(10)..header_field(10) + 8]
            .try_into()
            .unwrap(),
    ) as usize;
    let frame_of = header + n_frame_bytes;
    let mut forged = bytes.clone();
    forged[frame_of..frame_of + 8].copy_from_slice(&1_000_000u64.to_le_bytes());
    reseal(&mut forged);
    let e = ReplayBuffer::read_from(&mut forged.as_slice()).unwrap_err();
    assert!(
        format!("{e:#}").contains("refers to frame 1000000"),
        "{e:#}"
    );

    // An action the agent does not have.
    let actions = frame_of + 25 * (8 + 4);
    let mut forged = bytes.clone();
    forged[actions..actions + 4].copy_from_slice(&7u32.to_le_bytes());
    reseal(&mut forged);
    let back = ReplayBuffer::read_from(&mut forged.as_slice()).unwrap();
    let e = back.check_actions(3).unwrap_err();
    assert!(e.to_string().contains("has action 7"), "{e}");
    assert!(buf.check_actions(3).is_ok());
}

#[test]
fn load_names_the_file_and_refuses_truncated_or_random_files() {
    let (buf, bytes) = saved();
    let dir = std::env::temp_dir().join(format!("rlrt-replay-load-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("replay.bin");
    buf.save(&path).unwrap();
    assert_eq!(ReplayBuffer::load(&path, 3).unwrap(), buf);

    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let e = format!("{:#}", ReplayBuffer::load(&path, 3).unwrap_err());
    assert!(e.contains(&path.display().to_string()), "{e}");
    assert!(e.contains("truncated or overwritten"), "{e}");

    // Random bytes after a valid magic number and header length.
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut random = bytes.clone();
    rand::RngCore::fill_bytes(&mut rng, &mut random[8..]);
    std::fs::write(&path, &random).unwrap();
    let e = format!("{:#}", ReplayBuffer::load(&path, 3).unwrap_err());
    assert!(e.contains(&path.display().to_string()), "{e}");

    // A capacity no machine has memory for is refused before anything is allocated.
    let mut huge = bytes.clone();
    huge[header_field(0)..header_field(0) + 8].copy_from_slice(&(1u64 << 50).to_le_bytes());
    huge[header_field(11)..header_field(11) + 8].copy_from_slice(&0u64.to_le_bytes());
    let e = format!(
        "{:#}",
        ReplayBuffer::read_from(&mut huge.as_slice()).unwrap_err()
    );
    assert!(e.contains("is available"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_buffer_larger_than_memory_is_refused_with_the_capacity_that_fits() {
    let e = ReplayBuffer::new(100_000_000_000, 4, &[96, 96], true).unwrap_err();
    let e = e.to_string();
    assert!(
        e.contains("a replay buffer of 100000000000 transitions"),
        "{e}"
    );
    assert!(e.contains("fits (half the memory available"), "{e}");
}
