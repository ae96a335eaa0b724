"""Learning interfaces that need no learning library.

``features`` is the agent's observation and action; ``policy`` turns a policy into a planner.
They sit above ``experiment`` (they read the scenario's truth and the metrics' definitions);
``fieldseek.envs`` wraps them in Gymnasium and PettingZoo, which only it imports.
"""
