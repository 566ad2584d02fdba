//! QoS profiles as rosbag2 records them (channel metadata `offered_qos_profiles`, and in the
//! bag's metadata), and the YAML rosbag2 (metadata version 9) writes for them. Written by hand:
//! the format is small and fixed, and it keeps a YAML library out of the dependency tree.

/// History policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum History {
    /// Keep the last `depth` samples.
    KeepLast,
    /// Keep every sample (up to resource limits).
    KeepAll,
}

/// Reliability policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    /// Every sample is delivered, retransmitted if need be.
    Reliable,
    /// Samples may be lost.
    BestEffort,
}

/// Durability policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Late-joining subscribers get no earlier samples.
    Volatile,
    /// Late-joining subscribers get the last `depth` samples.
    TransientLocal,
}

/// A publisher's offered QoS profile. Deadline, lifespan and liveliness lease are infinite and
/// liveliness automatic, as for rclcpp's default publisher profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// History policy.
    pub history: History,
    /// Samples kept with [`History::KeepLast`].
    pub depth: u32,
    /// Reliability policy.
    pub reliability: Reliability,
    /// Durability policy.
    pub durability: Durability,
}

impl Default for Qos {
    /// rclcpp's default: keep last 10, reliable, volatile.
    fn default() -> Self {
        Qos {
            history: History::KeepLast,
            depth: 10,
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
        }
    }
}

/// RMW_DURATION_INFINITE as rosbag2 writes it.
const INFINITE_SEC: &str = "9223372036";
const INFINITE_NSEC: &str = "854775807";

impl Qos {
    /// The profile as one YAML list item, every line prefixed by `indent`.
    pub(crate) fn yaml_item(&self, indent: &str) -> String {
        let history = match self.history {
            History::KeepLast => "keep_last",
            History::KeepAll => "keep_all",
        };
        let reliability = match self.reliability {
            Reliability::Reliable => "reliable",
            Reliability::BestEffort => "best_effort",
        };
        let durability = match self.durability {
            Durability::Volatile => "volatile",
            Durability::TransientLocal => "transient_local",
        };
        let inf = format!("\n{indent}    sec: {INFINITE_SEC}\n{indent}    nsec: {INFINITE_NSEC}");
        format!(
            "{indent}- history: {history}\n\
             {indent}  depth: {}\n\
             {indent}  reliability: {reliability}\n\
             {indent}  durability: {durability}\n\
             {indent}  deadline:{inf}\n\
             {indent}  lifespan:{inf}\n\
             {indent}  liveliness: automatic\n\
             {indent}  liveliness_lease_duration:{inf}\n\
             {indent}  avoid_ros_namespace_conventions: false",
            self.depth
        )
    }

    /// The `offered_qos_profiles` channel metadata value: a YAML list of this one profile.
    pub fn offered_qos_profiles_yaml(&self) -> String {
        self.yaml_item("")
    }
}

/// A YAML double-quoted scalar.
pub(crate) fn yaml_str(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\x{:02x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// One topic's entry in the bag metadata.
pub(crate) struct TopicSummary<'a> {
    pub name: &'a str,
    pub type_name: &'a str,
    pub qos: Qos,
    pub message_count: u64,
}

/// The bag's metadata (rosbag2 metadata version 9), as written into the `rosbag2` metadata
/// record's `serialized_metadata` (the content of `metadata.yaml` under
/// `rosbag2_bagfile_information`).
pub(crate) fn bag_metadata_yaml(
    file_name: &str,
    start_ns: u64,
    duration_ns: u64,
    topics: &[TopicSummary<'_>],
    ros_distro: &str,
) -> String {
    let count: u64 = topics.iter().map(|t| t.message_count).sum();
    let mut y = String::new();
    y.push_str("version: 9\nstorage_identifier: mcap\n");
    y.push_str(&format!("duration:\n  nanoseconds: {duration_ns}\n"));
    y.push_str(&format!(
        "starting_time:\n  nanoseconds_since_epoch: {start_ns}\n"
    ));
    y.push_str(&format!("message_count: {count}\n"));
    if topics.is_empty() {
        y.push_str("topics_with_message_count: []\n");
    } else {
        y.push_str("topics_with_message_count:\n");
        for t in topics {
            y.push_str(&format!(
                "  - topic_metadata:\n      name: {}\n      type: {}\n      \
                 serialization_format: cdr\n      offered_qos_profiles:\n{}\n      \
                 type_description_hash: \"\"\n    message_count: {}\n",
                yaml_str(t.name),
                yaml_str(t.type_name),
                t.qos.yaml_item("        "),
                t.message_count
            ));
        }
    }
    y.push_str("compression_format: \"\"\ncompression_mode: \"\"\n");
    y.push_str(&format!(
        "relative_file_paths:\n  - {}\n",
        yaml_str(file_name)
    ));
    y.push_str(&format!(
        "files:\n  - path: {}\n    starting_time:\n      nanoseconds_since_epoch: {start_ns}\n    \
         duration:\n      nanoseconds: {duration_ns}\n    message_count: {count}\n",
        yaml_str(file_name)
    ));
    y.push_str("custom_data: ~\n");
    y.push_str(&format!("ros_distro: {}", yaml_str(ros_distro)));
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qos_yaml_shape() {
        let y = Qos::default().offered_qos_profiles_yaml();
        assert!(y.starts_with("- history: keep_last\n  depth: 10\n  reliability: reliable\n"));
        assert!(y.contains("  deadline:\n    sec: 9223372036\n    nsec: 854775807\n"));
        assert!(y.ends_with("avoid_ros_namespace_conventions: false"));
    }

    #[test]
    fn yaml_quoting() {
        assert_eq!(yaml_str("/a\"b\\c"), "\"/a\\\"b\\\\c\"");
    }
}
