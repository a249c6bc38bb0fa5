"""Opens a bag folder written by `posefix run --bag` as the ROS 2 tools that open a bag by its
folder do: `rosbags.rosbag2.Reader` on the folder, which reads metadata.yaml first and the MCAP
it names after. Prints, as JSON, what the reader says (start, end, count, per topic the type,
serialization format, count, QoS) and how many messages of each topic decode from the
definitions in the file alone, and metadata.yaml itself as parsed by ruamel.yaml (the parser
rosbags uses), each topic's offered_qos_profiles string parsed too.

usage: python3 read_bag_folder.py FOLDER
"""
import json
import sys
from pathlib import Path

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from ruamel.yaml import YAML


def main(folder):
    folder = Path(folder)
    yaml = YAML(typ="safe")
    metadata = yaml.load((folder / "metadata.yaml").read_text())
    for t in metadata["rosbag2_bagfile_information"]["topics_with_message_count"]:
        q = t["topic_metadata"]["offered_qos_profiles"]
        t["topic_metadata"]["qos_parsed"] = yaml.load(q)
    out = {"metadata": metadata, "topics": {}}
    typestore = get_typestore(Stores.EMPTY)
    with Reader(folder) as reader:
        out["start_time"] = reader.start_time
        out["end_time"] = reader.end_time
        out["duration"] = reader.duration
        out["message_count"] = reader.message_count
        for c in reader.connections:
            typestore.register(get_types_from_msg(c.msgdef.data, c.msgtype))
            out["topics"][c.topic] = {
                "type": c.msgtype,
                "count": c.msgcount,
                "serialization_format": c.ext.serialization_format,
                "qos": [
                    {"reliability": q.reliability.name, "durability": q.durability.name,
                     "depth": q.depth}
                    for q in c.ext.offered_qos_profiles
                ],
                "decoded": 0,
            }
        for c, _, raw in reader.messages():
            typestore.deserialize_cdr(raw, c.msgtype)
            out["topics"][c.topic]["decoded"] += 1
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
