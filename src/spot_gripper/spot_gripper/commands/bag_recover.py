"""``spot-gripper bag-recover BAG [--output DIR]``: rebuild a bag whose recorder was killed.

A recorder stopped by Ctrl-C or SIGTERM closes its bag. One that was killed (SIGKILL, power
loss) leaves the storage file without ``metadata.yaml``; the messages it had flushed (every
``flush_period`` seconds) are still there, and so is what the metadata would have held: the
topics with their offered QoS and type hashes, the ``case`` label and the other
``custom_data``, the ROS distribution. This copies them into a new, complete bag
(:func:`spot_gripper.bags.recover_bag`), default ``<BAG>_recovered``; the original stays as it
was. Bags from ``ros2 bag record`` have ``ros2 bag reindex`` for the same purpose.
"""

import argparse
import json
from pathlib import Path
import sys

from spot_gripper.bags import BagError, BagReader, recover_bag
from spot_gripper.commands.outputs import OutputFolder, staged


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('bag', metavar='BAG', help='the bag directory left by a killed recorder')
    parser.add_argument('--output', metavar='DIR', default=None,
                        help='the new bag directory (default <BAG>_recovered; must not exist)')


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit status."""
    bag = Path(args.bag)
    output = Path(args.output) if args.output else bag.with_name(bag.name + '_recovered')
    # built under a temporary name and moved into place complete (commands.outputs)
    folder = OutputFolder(output, 'bag-recover', option='--output', replace=False)
    try:
        with staged(folder):
            assert folder.staging is not None
            _, counts = recover_bag(bag, folder.staging)
        with BagReader(output) as recovered:
            custom_data = recovered.custom_data
    except BagError as error:
        print(f'spot-gripper bag-recover: {error}', file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps({'bag': str(args.bag), 'output': str(output), 'counts': counts,
                          'custom_data': custom_data}))
        return 0
    print(f'{output}: {sum(counts.values())} messages recovered'
          + ''.join(f', {key} {value}' for key, value in custom_data.items()))
    for topic, count in counts.items():
        print(f'  {topic:32s} {count}')
    return 0
