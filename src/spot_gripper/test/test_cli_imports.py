"""The command line imports only the subcommand it runs."""

import subprocess
import sys

import pytest

from spot_gripper.config import config_path

PROBE = '''
import sys
from spot_gripper.cli import main
status = main(sys.argv[1:])
heavy = sorted(m for m in ('matplotlib', 'spot_gripper.bags', 'spot_gripper.commands.analyze',
                           'spot_gripper.commands.campaign') if m in sys.modules)
print('loaded:' + ','.join(heavy))
'''


@pytest.mark.parametrize('argv', [
    ['l1-check', str(config_path('controllers/l1.yaml'))],
    ['simulate', '--controller', 'pid', '--duration', '30'],
])
def test_a_subcommand_does_not_import_the_others_or_matplotlib(argv):
    done = subprocess.run([sys.executable, '-c', PROBE, *argv], capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == 'loaded:'


def test_the_list_of_subcommands_still_names_every_one(capsys):
    from spot_gripper.cli import COMMANDS, main
    with pytest.raises(SystemExit):
        main(['--help'])
    out = capsys.readouterr().out
    assert all(name in out for name in COMMANDS)
