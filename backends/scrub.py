"""Credentials never written: scrub their values from text, redact the user-info of URLs.

A credential is the value (8 characters or more) of an environment variable whose name has
a credential word (OPENAI_API_KEY, HF_TOKEN, AWS_SECRET_ACCESS_KEY, AZURE_AD_TOKEN, DB_PASSWORD),
the password or a query-parameter value of a URL in any variable, or a secret registered here
(the password and query values of an --api-base URL, an api_key option). A URL is stored and
shown with its password and every query value masked (http://127.0.0.1:8080/v1?key=***), and
its ?NAME=VALUE / &NAME=VALUE pairs are masked in any text whatever the value's length. Answers, errors
and cache rows pass through scrub() where they enter the system (backends.client,
backends.cache), so nothing downstream sees them.
"""

from __future__ import annotations

import os
import threading
from typing import Any
from urllib.parse import urlsplit, urlunsplit

from llmscaffold.backends.types import BackendError

MASK = "***"
"""What a credential is replaced with."""
MIN_SECRET = 8
"""Shorter values are not scrubbed: they would mangle ordinary text ('true', '8080')."""

# Words of a variable name that make its value a credential. Whole words only: TOKENIZERS_PARALLELISM,
# KEYBOARD or PWD (the working folder, which reports name) are not credentials.
_WORDS = frozenset({"KEY", "KEYS", "APIKEY", "TOKEN", "TOKENS", "SECRET", "SECRETS", "PASSWORD", "PASSWD",
                    "CREDENTIAL", "CREDENTIALS", "AUTH", "AUTHORIZATION", "PAT", "SAS", "SIG", "SIGNATURE"})
# AUTH alone names sockets and paths too (SSH_AUTH_SOCK): a value that is a path is not scrubbed.
_NOT_SECRET_SUFFIXES = ("_SOCK", "_FILE", "_PATH", "_DIR", "_URL_FILE")

# Variables that may come to hold a URL with a password: watched for changes like credentials.
_URL_SUFFIXES = ("_BASE", "_URL", "_URI", "_HOST", "_ENDPOINT", "_PROXY")

_LOCK = threading.Lock()
_REGISTERED: set[str] = set()
_PAIRS: dict[str, str] = {}  # "?key=SECRET" -> "?key=***": a short query value is still masked in its URL
_REAL_URLS: dict[str, str] = {}
_ENV_MEMO: tuple[int, tuple[tuple[str, str], ...], tuple[str, ...]] | None = None


def is_credential_name(name: str) -> bool:
    """True for environment variable names whose values are credentials."""
    upper = name.upper()
    if upper.endswith(_NOT_SECRET_SUFFIXES):
        return False
    return any(word in _WORDS for word in upper.replace("-", "_").split("_"))


def url_password(value: str) -> str | None:
    """The password (or lone user token) in a URL's user-info, or None."""
    if "@" not in value or "://" not in value:
        return None
    try:
        parts = urlsplit(value.strip())
        password, user = parts.password, parts.username
    except ValueError:
        return None
    return password or user or None


def query_values(value: str) -> list[tuple[str, str]]:
    """The (name, value) pairs of a URL's query string that have a value, or [] for anything else."""
    if "://" not in value or "?" not in value:
        return []
    try:
        query = urlsplit(value.strip()).query
    except ValueError:
        return []
    return [(n, v) for n, _, v in (p.partition("=") for p in query.split("&")) if v and v != MASK]


def _env_secrets() -> tuple[str, ...]:
    global _ENV_MEMO
    env = os.environ
    # Rescanned when a variable is added or removed, or one that held a secret changes: checking
    # those few is much cheaper than reading the whole environment on every answer.
    memo = _ENV_MEMO
    if memo is not None and memo[0] == len(env) and all(env.get(k) == v for k, v in memo[1]):
        return memo[2]
    found, watched = [], []
    for name, value in env.items():
        secret = is_credential_name(name) and len(value) >= MIN_SECRET and not value.startswith(("/", "./"))
        if secret:
            found.append(value)
        pw = url_password(value)
        if pw is not None and len(pw) >= MIN_SECRET:
            found.append(pw)
        found += [v for _, v in query_values(value) if len(v) >= MIN_SECRET]
        if secret or pw is not None or is_credential_name(name) or name.upper().endswith(_URL_SUFFIXES):
            watched.append((name, value))
    out = tuple(sorted(set(found), key=len, reverse=True))
    _ENV_MEMO = (len(env), tuple(watched), out)
    return out


def register_secret(value: Any) -> None:
    """Scrub this value from everything written from now on in this process (if long enough)."""
    if isinstance(value, str) and len(value) >= MIN_SECRET:
        with _LOCK:
            _REGISTERED.add(value)


def secrets() -> tuple[str, ...]:
    """Every value scrubbed now, longest first (so a key containing another is masked whole)."""
    with _LOCK:
        extra = tuple(_REGISTERED)
    env = _env_secrets()
    if not extra:
        return env
    return tuple(sorted(set(env) | set(extra), key=len, reverse=True))


def scrub(text: Any) -> Any:
    """text with every credential replaced by ***; anything not a str is returned unchanged."""
    if not isinstance(text, str) or not text:
        return text
    for secret in secrets():
        if secret in text:
            text = text.replace(secret, MASK)
    if _PAIRS and "=" in text:
        with _LOCK:
            pairs = sorted(_PAIRS.items(), key=lambda kv: len(kv[0]), reverse=True)
        for real, masked in pairs:
            if real in text:
                text = text.replace(real, masked)
    return text


def scrub_data(value: Any) -> Any:
    """scrub() applied to every string in nested dicts, lists and tuples."""
    if isinstance(value, str):
        return scrub(value)
    if isinstance(value, dict):
        return {scrub_data(k): scrub_data(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(scrub_data(v) for v in value)
    return value


def check_api_base(url: Any, where: str = "--api-base") -> str:
    """url if it is an http(s) URL with a host; BackendError (one line) otherwise, an empty one included."""
    if not isinstance(url, str) or not url.strip():
        raise BackendError(f"{where} is empty: give the server's URL, e.g. http://127.0.0.1:8080/v1, or leave "
                           "the option out (an empty one would send your key to the provider's default address)")
    try:
        parts = urlsplit(url.strip())
        host = parts.hostname
        parts.port  # noqa: B018 - raises ValueError for a port that is no number
    except ValueError as exc:
        raise BackendError(f"{where} {redact_url(url, remember=False)!r} is not a URL ({exc})") from None
    if parts.scheme not in ("http", "https") or not host:
        raise BackendError(f"{where} {redact_url(url, remember=False)!r} is not an http(s) URL with a host; "
                           "write e.g. http://127.0.0.1:8080/v1")
    return url.strip()


def redact_url(url: str, remember: bool = True) -> str:
    """url with its user-info password (or lone user token) and every query-parameter value replaced by ***.

    remember: keep the real URL in this process's memory (never on disk), so that reveal_url
    gives it back to the client that calls the server, and scrub its secrets everywhere.
    """
    if not isinstance(url, str):
        return url
    secret = url_password(url)
    pairs = query_values(url)
    if (secret is None or secret == MASK) and not pairs:  # none, or redacted already (a stored config read back)
        return url
    parts = urlsplit(url.strip())
    if secret is not None and secret != MASK:
        host = parts.netloc.rpartition("@")[2]
        user = parts.username if parts.password else None
        parts = parts._replace(netloc=f"{user}:{MASK}@{host}" if user else f"{MASK}@{host}")
    if pairs:
        query = "&".join(f"{n}={MASK}" if v else p for p in parts.query.split("&")
                         for n, _, v in [p.partition("=")])
        parts = parts._replace(query=query)
    redacted = urlunsplit(parts)
    if remember:
        register_secret(secret if secret != MASK else None)
        with _LOCK:
            # As written in a URL only ("//user:pw@", "?name=value", "&name=value"): a short value
            # is masked where its URL is quoted, and ordinary text holding "c=x" is left alone.
            if secret is not None and secret != MASK:
                real = urlsplit(url.strip())
                who = f"{real.username}:" if real.password else ""
                _PAIRS[f"//{who}{secret}@"] = f"//{who}{MASK}@"
            for name, value in pairs:
                for sep in "?&":
                    _PAIRS[f"{sep}{name}={value}"] = f"{sep}{name}={MASK}"
                if len(value) >= MIN_SECRET:
                    _REGISTERED.add(value)
            _REAL_URLS[redacted] = url.strip()
    return redacted


def reveal_url(url: str) -> str:
    """The real URL behind a redacted one (from this process's memory); BackendError if unknown."""
    if not isinstance(url, str) or (f"{MASK}@" not in url and f"={MASK}" not in url):
        return url
    with _LOCK:
        real = _REAL_URLS.get(url)
    if real is None:
        raise BackendError(f"api_base {url} had credentials, which are never stored: give the URL again "
                           "(--api-base) in this process")
    return real
