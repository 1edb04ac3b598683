"""The real logs shipped inside the package (sources and licences in ``NOTICE.md`` here).

>>> sorted(SHIPPED_LOGS)[:4]
['acapulco', 'aces', 'bu353s4', 'csail']
>>> len(CORPUS_LOGS)
9
>>> shipped_log_path("freiburg-campus").name
'freiburg-campus-corrected.log.gz'
"""

from __future__ import annotations

from pathlib import Path

from corobot_env.core.errors import CorobotError

DATA_DIR = Path(__file__).resolve().parent

#: name → (file inside this folder, reader format, rig file shipped for it).
SHIPPED_LOGS: dict[str, tuple[str, str, str]] = {
    "freiburg-campus": (
        "freiburg-campus/freiburg-campus-corrected.log.gz",
        "carmen",
        "freiburg-campus.toml",
    ),
    "bu353s4": ("bu353s4/bu353s4.log", "nmea", "bu353s4.toml"),
    "husky-test1": ("husky-test1/test1.bag", "rosbag", "husky-test1.toml"),
}

#: The nine Radish CARMEN logs of the world corpus (``radish/``; ``NOTICE.md``): short name →
#: file stem. Each is also a shipped world of the same name (:mod:`corobot_env.worlds.load`).
CORPUS_LOGS: dict[str, str] = {
    "acapulco": "acapulco-corrected",
    "aces": "aces-corrected",
    "csail": "csail-corrected",
    "fhw": "fhw-corrected",
    "fr079": "freiburg-079-corrected",
    "fr101": "freiburg-101-corrected",
    "infinite-corridor": "infinite-corridor-corrected",
    "orebro": "orebro-corrected",
    "seattle": "seattle-corrected",
}
#: What each place of the corpus is (``corobot worlds list``): name → (place, setting).
PLACES: dict[str, tuple[str, str]] = {
    "freiburg-campus": ("University of Freiburg campus", "outdoor"),
    "acapulco": ("Acapulco Convention Center", "indoor"),
    "aces": ("ACES building, UT Austin", "indoor"),
    "csail": ("MIT CSAIL building", "indoor"),
    "fhw": ("FHW museum", "indoor"),
    "fr079": ("University of Freiburg, building 079", "indoor"),
    "fr101": ("University of Freiburg, building 101", "indoor"),
    "infinite-corridor": ("MIT Infinite Corridor", "indoor"),
    "orebro": ("Örebro University", "indoor"),
    "seattle": ("University of Washington, Seattle", "indoor"),
}
SHIPPED_LOGS.update(
    {k: (f"radish/{v}.log.gz", "carmen", "carmen-planar.toml") for k, v in CORPUS_LOGS.items()}
)


def shipped_log_path(name: str) -> Path:
    """Path of a shipped log by name; raises :class:`CorobotError` naming the valid names."""
    try:
        rel = SHIPPED_LOGS[name][0]
    except KeyError:
        raise CorobotError(
            f"no shipped log named {name!r}; shipped logs are {', '.join(sorted(SHIPPED_LOGS))}"
        ) from None
    return DATA_DIR / rel


def shipped_rig_path(name: str) -> Path:
    """Path of the rig TOML shipped for a log name (``rigs/<file>`` in this folder)."""
    shipped_log_path(name)
    return DATA_DIR / "rigs" / SHIPPED_LOGS[name][2]
