import subprocess
import sys

BLOCK = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('gymnasium', 'pettingzoo'):
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
"""


def test_the_core_package_imports_without_gymnasium_and_pettingzoo():
    code = BLOCK + (
        "import fieldseek, fieldseek.cli.commands, fieldseek.experiment.session\n"
        "import fieldseek.agent.policy, fieldseek.studies.compare\n"
        "try:\n    import fieldseek.envs\nexcept ImportError as e:\n    print('envs:', e)\n"
        "print(sorted(m for m in sys.modules if m.startswith(('gymnasium', 'pettingzoo'))))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert "envs: blocked: gymnasium" in out.stdout
    assert out.stdout.strip().endswith("[]")


def test_importing_envs_registers_the_id_once():
    import gymnasium as gym

    import fieldseek.envs

    assert fieldseek.envs.ENV_ID in gym.registry
    spec = gym.spec(fieldseek.envs.ENV_ID)
    assert spec.vector_entry_point == "fieldseek.envs.vector:FieldSeekVectorEnv"
