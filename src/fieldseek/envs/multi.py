from fieldseek.envs.single import FieldSeekEnv as FieldSeekParallelEnv
def parallel_env(**kw): pass
