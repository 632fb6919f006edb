"""The formalizer's words: verbs, fillers, colours, sizes, nouns, and how a noun phrase such as
"the bigger of the two bowls" is read and resolved to scene entities.

Reading (:func:`read_phrase`) is syntax only: it needs the scene's vocabulary (its category,
colour and entity names) but not its poses. Resolving (:func:`resolve`) picks the entities:

* category: the head noun or a synonym ("block" -> cube, "cup" -> mug, "dish" -> plate or
  bowl); a synonym that stands for several categories resolves only where the scene leaves one
  candidate;
* colour: the entity's label colour ("grey" and "gray" are one colour);
* size: a label size when some candidate carries one ("the large plate"), otherwise the
  candidate with the largest (or smallest) footprint radius, then height, if it is unique
  ("the bigger of the two bowls", "the small mug");
* pronouns: "it" is the last single entity acted on or talked about, "them" the last group,
  "the other one" the one entity of the same category as the last that was not mentioned yet;
* counts: "the three blocks" must match exactly three; exceptions: "all cubes but the blue
  one" / "except" / "other than" remove their matches;
* superlatives: "the cube closest to the plate", "nearest the robot" (the robot base is the
  origin), "farthest from", "the leftmost cube", "the bowl on the left" pick the one extreme
  candidate by the scene's poses.

A scene's own categories are nouns that win over the built-in synonyms ("box" means the scene's
boxes where it has some, a cube otherwise); multi-word categories are one noun
("paper_towel"); plurals the rules miss ("boxs") go through lemminflect's noun lemmatizer.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

from stepstl.errors import DependencyNotInstalled, EntityReferenceError
from stepstl.world.scene import Entity, Role, Scene

COLORS = frozenset({
    "red", "green", "blue", "yellow", "pink", "white", "black", "grey", "gray", "purple",
    "orange", "brown", "cyan", "magenta", "violet", "silver", "gold", "beige", "teal",
})
_COLOR_ALIAS = {"gray": "grey"}

#: Size words -> the direction they pick ("small" or "large").
SIZE_WORDS: dict[str, str] = {
    "small": "small", "little": "small", "tiny": "small", "smaller": "small",
    "smallest": "small", "short": "small", "shorter": "small",
    "big": "large", "large": "large", "bigger": "large", "larger": "large", "biggest": "large",
    "largest": "large", "huge": "large", "tall": "large", "taller": "large", "tallest": "large",
}

#: Nouns -> the categories they may stand for (scene categories are added per scene).
SYNONYMS: dict[str, tuple[str, ...]] = {
    "block": ("cube",), "cube": ("cube",), "box": ("cube",),
    "cup": ("mug",), "mug": ("mug",),
    "dish": ("plate", "bowl"), "plate": ("plate",), "bowl": ("bowl",),
    "tray": ("tray",), "stove": ("stove",), "hob": ("stove",), "cooker": ("stove",),
    "container": ("bowl", "plate", "tray"),
}
_PLURALS = {"dishes": "dish", "boxes": "box"}

#: Nouns for "anything" (roles or every entity); None: every entity.
GENERIC = {"object": None, "thing": None, "item": None, "obstacle": "obstacle"}

DETERMINERS = ("the", "a", "an", "this", "that")
QUANTIFIERS = ("every", "each", "all", "both", "any")

#: Words dropped wherever they stand (politeness and manner words that change nothing).
FILLERS = frozenset({"please", "kindly", "carefully", "gently", "now", "just", "also",
                     "ok", "okay", "thanks", "simply", "slightly", "softly", "neatly"})


def color_key(word: str) -> str:
    return _COLOR_ALIAS.get(word, word)


@dataclass(frozen=True)
class Phrase:
    """A noun phrase as written (syntax only; :func:`resolve` grounds it).

    Attributes:
        text: the words, as they appear in the instruction.
        pronoun: "it", "them" or "other" (for "the other one"), else None.
        name: an entity name written as such ("red_cube").
        colors: colour words.
        size: "small" / "large" from a size word.
        head: the noun's singular form (a key of the vocabulary), None for "one"/bare colours.
        plural: the noun was plural ("the cubes").
        count: the number in "of the two bowls" or "the three blocks".
        quantified: "every", "each", "all" came first.
        exclude: the phrases after "but" / "except" / "other than" ("all cubes but the blue one").
        rank: a superlative that picks one candidate: ("near" | "far", reference or None for the
            robot) from "the cube closest to the plate", or ("left" | "right" | "front" |
            "back", None) from "the leftmost cube".
    """

    text: str
    pronoun: str | None = None
    name: str | None = None
    colors: tuple[str, ...] = ()
    size: str | None = None
    head: str | None = None
    plural: bool = False
    count: int | None = None
    quantified: bool = False
    exclude: tuple[Phrase, ...] = ()
    rank: tuple[str, Phrase | None] | None = None


@dataclass(frozen=True)
class Vocabulary:
    """Nouns and names of one scene."""

    nouns: dict[str, tuple[str, ...]]
    names: frozenset[str]
    #: multi-word category nouns as word tuples -> their one-token key ("paper_towel")
    compounds: dict[tuple[str, ...], str] = field(default_factory=dict)

    @classmethod
    def of(cls, scene: Scene) -> Vocabulary:
        """The built-in synonyms plus the scene's categories; a category of the scene is its own
        noun ("box" means the scene's boxes when it has some, a cube otherwise)."""
        nouns = dict(SYNONYMS)
        cats = {e.label.category for e in scene.entities}
        compounds: dict[tuple[str, ...], str] = {}
        for cat in sorted(cats):
            key = "_".join(cat.lower().split())
            nouns[key] = (cat,)
            parts = tuple(key.split("_"))
            if len(parts) > 1:
                compounds[parts] = key
                compounds[parts[:-1] + (_plural(parts[-1]),)] = _plural(key)
        return cls(nouns, frozenset(scene.names), compounds)

    def singular(self, word: str) -> tuple[str, bool] | None:
        """The noun key for ``word`` and whether it was plural, or None."""
        if word in self.nouns or word in GENERIC:
            return word, False
        if word in _PLURALS:
            return _PLURALS[word], True
        if word.endswith("s") and (word[:-1] in self.nouns or word[:-1] in GENERIC):
            return word[:-1], True
        if word.endswith("es") and word[:-2] in self.nouns:
            return word[:-2], True
        lemma = noun_lemma(word)
        if lemma != word and (lemma in self.nouns or lemma in GENERIC):
            return lemma, True
        return None


def _plural(word: str) -> str:
    return word + ("es" if word.endswith(("s", "x", "sh", "ch")) else "s")


def _lemmatizer():
    """lemminflect's ``getLemma`` (a core dependency), with an install hint when it is missing."""
    try:
        from lemminflect import getLemma
    except ImportError as exc:  # pragma: no cover - exercised only in a broken install
        raise DependencyNotInstalled(
            "the offline formalizer needs 'lemminflect' (its verb and plural lemmatizer), which "
            "is not installed; install stepstl again with: pip install -c constraints.txt -e ."
        ) from exc
    return getLemma


@functools.lru_cache(maxsize=8192)
def noun_lemma(word: str) -> str:
    """The singular of ``word`` by lemminflect's noun lemmatizer (``word`` when it has none)."""
    got = _lemmatizer()(word, upos="NOUN")
    return got[0] if got else word


@functools.lru_cache(maxsize=8192)
def verb_lemma(word: str) -> str:
    """The base form of a verb ("placing", "placed", "puts" -> "place" / "put") by lemminflect."""
    got = _lemmatizer()(word, upos="VERB")
    return got[0] if got else word


_COUNTS = {"two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8}
_EDGE_ADJ = {"leftmost": "left", "rightmost": "right", "frontmost": "front", "backmost": "back",
             "hindmost": "back"}
_NEAR_ADJ = {"closest": "near", "nearest": "near", "closer": "near", "nearer": "near",
             "farthest": "far", "furthest": "far", "farther": "far", "further": "far"}
_ROBOT = (("the", "robot"), ("you",), ("me",), ("us",), ("the", "base"),
          ("the", "robot", "base"), ("the", "arm"))
_EXCEPT = (("except", "for"), ("except",), ("but", "not"), ("but",), ("other", "than"),
           ("apart", "from"), ("besides",), ("save", "for"), ("excluding",), ("not", "counting"))


def _at(words: Sequence[str], j: int, seq: tuple[str, ...]) -> bool:
    return tuple(words[j:j + len(seq)]) == seq


def _postmodifiers(words: Sequence[str], j: int, vocab: Vocabulary,
                   ph: Phrase) -> tuple[Phrase, int]:
    """Read "that is closest to X" / "nearest the robot" / "but the blue one" after a noun."""
    n = len(words)
    k = j
    for lead in (("that", "is"), ("which", "is"), ("that", "are"), ("which", "are")):
        if _at(words, k, lead) and k + 2 < n and words[k + 2] in _NEAR_ADJ:
            k += 2
            break
    if k < n and words[k] in _NEAR_ADJ and ph.rank is None:
        how = _NEAR_ADJ[words[k]]
        k += 1
        if k < n and words[k] in ("to", "from"):
            k += 1
        elif k + 1 < n and words[k] == "away" and words[k + 1] == "from":
            k += 2
        robot = next((r for r in _ROBOT if _at(words, k, r)), None)
        if robot is not None and not (robot == ("the", "robot") and _at(words, k + 2, ("'s",))):
            ph = Phrase(**{**ph.__dict__, "rank": (how, None)})
            j = k + len(robot)
        else:
            got = read_phrase(words, k, vocab, _inner=True)
            if got is not None:
                ph = Phrase(**{**ph.__dict__, "rank": (how, got[0])})
                j = got[1]
    for lead in (("that", "is"), ("which", "is"), ()):  # "which is furthest to the right"
        k = j + len(lead)
        if ph.rank is None and _at(words, j, lead) and k < n and words[k] in (
                "furthest", "farthest", "most", "the"):
            k += 1
            if _at(words, k, ("to", "the")):
                k += 2
            if k < n and words[k] in ("left", "right") and not (
                    k + 1 < n and words[k + 1] in ("of", "side", "-", "hand")):
                ph = Phrase(**{**ph.__dict__, "rank": (words[k], None)})
                j = k + 1
                break
    for side, how in ((("on", "the", "left"), "left"), (("on", "the", "right"), "right"),
                      (("at", "the", "back"), "back"), (("at", "the", "front"), "front")):
        if ph.rank is None and _at(words, j, side) and not (
                j + 3 < n and words[j + 3] in ("of", "side", "-", "hand")):
            ph = Phrase(**{**ph.__dict__, "rank": (how, None)})
            j += 3
            break
    if ph.plural or ph.quantified:
        for ex in _EXCEPT:
            if not _at(words, j, ex):
                continue
            k = j + len(ex)
            excluded: list[Phrase] = []
            while True:
                got = read_phrase(words, k, vocab, bare_colors=True, _inner=True)
                if got is None:
                    break
                excluded.append(got[0])
                k = got[1]
                if k + 1 < n and words[k] in ("and", "or", ",") and read_phrase(
                        words, k + 1, vocab, bare_colors=True, _inner=True) is not None:
                    k += 1
                    continue
                break
            if excluded:
                ph = Phrase(**{**ph.__dict__, "exclude": tuple(excluded)})
                j = k
            break
    return ph, j


def read_phrase(words: Sequence[str], i: int, vocab: Vocabulary,
                *, bare_colors: bool = False, _inner: bool = False) -> tuple[Phrase, int] | None:
    got = _read_phrase(words, i, vocab, bare_colors=bare_colors)
    if got is None or _inner:
        return got
    ph, j = got
    if ph.pronoun is not None or ph.name is not None:
        return got
    return _postmodifiers(words, j, vocab, ph)


def _read_phrase(words: Sequence[str], i: int, vocab: Vocabulary,
                 *, bare_colors: bool = False) -> tuple[Phrase, int] | None:
    """Read a noun phrase at ``words[i]``; returns (phrase with ``text`` unset, end) or None.

    Args:
        words: normalized words.
        i: where to start.
        vocab: the scene's nouns and names.
        bare_colors: accept a colour without a noun ("stack red on green").
    """
    n = len(words)
    if i >= n:
        return None
    w = words[i]
    if w == "whichever" and i + 2 < n:  # "whichever bowl is closer"
        got = vocab.singular(words[i + 1])
        k = i + 2
        if got is not None and k < n and words[k] in ("is", "one"):
            k += 2 if words[k] == "one" and k + 1 < n and words[k + 1] == "is" else 1
            if k < n and words[k] in ("closer", "nearer", "closest", "nearest"):
                k += 1
                if k + 1 < n and words[k] == "to" and words[k + 1] in ("it", "them"):
                    k += 2  # "whichever bowl is closer to it"
                return Phrase("", head=got[0], rank=("subject", None)), k
    if w == "it":
        return Phrase("", pronoun="it"), i + 1
    if w in ("them", "they"):
        return Phrase("", pronoun="them"), i + 1
    if w in vocab.names:
        return Phrase("", name=w), i + 1
    j = i
    quantified = False
    if words[j] in QUANTIFIERS:
        quantified = True
        j += 1
        if j < n and words[j] in ("the", "of"):
            j += 1
            if j < n and words[j] == "the":
                j += 1
    elif words[j] in DETERMINERS:
        j += 1
        if j < n and words[j] in vocab.names:
            return Phrase("", name=words[j]), j + 1
    if j < n and words[j] == "other":
        k = j + 1
        if k < n and words[k] in ("one", "ones"):
            return Phrase("", pronoun="other"), k + 1
        got = vocab.singular(words[k]) if k < n else None
        if got is not None:
            return Phrase("", pronoun="other", head=got[0]), k + 1
        return None
    # "the bigger of the (two) bowls"
    if j < n and words[j] in SIZE_WORDS and j + 2 < n and words[j + 1] == "of" \
            and words[j + 2] == "the":
        k = j + 3
        count = None
        if k < n and (words[k] in _COUNTS or words[k].isdigit()):
            count = _COUNTS.get(words[k]) or int(words[k])
            k += 1
        got = vocab.singular(words[k]) if k < n else None
        if got is not None and got[1]:
            return Phrase("", size=SIZE_WORDS[words[j]], head=got[0], count=count), k + 1
    count = None
    if j > i and j + 1 < n and (words[j] in _COUNTS or words[j].isdigit()) \
            and words[j - 1] in ("the", "all", "both"):
        count = _COUNTS.get(words[j]) or int(words[j])
        j += 1
    colors: list[str] = []
    size = None
    rank = None
    while j < n and (words[j] in COLORS or words[j] in SIZE_WORDS or words[j] in _EDGE_ADJ
                     or (words[j] in _NEAR_ADJ and j + 1 < n and vocab.singular(words[j + 1]))):
        if words[j] in COLORS:
            colors.append(color_key(words[j]))
        elif words[j] in _EDGE_ADJ:
            rank = (_EDGE_ADJ[words[j]], None)
        elif words[j] in _NEAR_ADJ:
            rank = (_NEAR_ADJ[words[j]], None)
        else:
            size = SIZE_WORDS[words[j]]
        j += 1
        if j + 1 < n and words[j] == "-" and words[j + 1] in ("coloured", "colored"):
            j += 2
    if j < n and words[j] in ("one", "ones") and (colors or size or rank):
        return Phrase("", colors=tuple(colors), size=size, plural=words[j] == "ones",
                      quantified=quantified, rank=rank), j + 1
    got = vocab.singular(words[j]) if j < n else None
    if got is not None:
        if count is not None and not got[1]:
            return None
        return Phrase("", colors=tuple(colors), size=size, head=got[0], plural=got[1],
                      quantified=quantified or count is not None, count=count, rank=rank), j + 1
    if bare_colors and colors and j > i and count is None:
        return Phrase("", colors=tuple(colors), size=size, rank=rank), j
    return None


@dataclass
class Context:
    """What pronouns refer to, updated as the plan is built (mutable, one per build path)."""

    last: str | None = None
    group: tuple[str, ...] = ()
    mentioned: list[str] = field(default_factory=list)

    def copy(self) -> Context:
        return Context(self.last, self.group, list(self.mentioned))

    def note(self, names: Sequence[str]) -> None:
        names = tuple(names)
        if len(names) == 1:
            self.last = names[0]
        elif names:
            self.group = names
        for nm in names:
            if nm not in self.mentioned:
                self.mentioned.append(nm)


def describe_entity(e: Entity) -> str:
    return f"{e.name} ({e.label})"


def listing(entities: Sequence[Entity]) -> str:
    return ", ".join(describe_entity(e) for e in entities) or "(none)"


def resolve(phrase: Phrase, scene: Scene, vocab: Vocabulary, ctx: Context, *,
            plural_ok: bool = False, pool: Sequence[Entity] | None = None) -> tuple[str, ...]:
    """The entity names ``phrase`` refers to (one, unless ``plural_ok`` and it is plural).

    Args:
        phrase: the phrase.
        scene: the scene.
        vocab: its vocabulary.
        ctx: pronoun context.
        plural_ok: a plural phrase ("the cubes") may stand for all its matches.
        pool: entities to choose from (default: all; bare colours: the manipulated ones first).

    Raises:
        EntityReferenceError: no entity matches, or several where one is needed; the message
            lists the candidates and how to tell them apart.
    """
    text = phrase.text or "(phrase)"
    if phrase.pronoun == "it":
        if ctx.last is None:
            raise EntityReferenceError(
                f"'{text}' refers to nothing: no object was mentioned before it; name the object, "
                "e.g. 'the red cube'", phrase=text)
        return (ctx.last,)
    if phrase.pronoun == "them":
        if not ctx.group:
            raise EntityReferenceError(
                f"'{text}' refers to nothing: no group of objects was mentioned before it; name "
                "them, e.g. 'the red cube and the green cube'", phrase=text)
        return ctx.group
    if phrase.name is not None:
        return (phrase.name,)
    if phrase.pronoun == "other":
        if phrase.head is not None:
            cats = vocab.nouns.get(phrase.head, ())
        elif ctx.last is not None:
            cats = (scene.get(ctx.last).label.category,)
        else:
            raise EntityReferenceError(
                f"'{text}': 'other' than what? nothing was mentioned before it; name the object",
                phrase=text)
        same = [e for e in scene.entities if e.label.category in cats]
        rest = [e for e in same if e.name not in ctx.mentioned]
        if len(rest) != 1:
            raise EntityReferenceError(
                f"'{text}' must leave exactly one candidate of the same kind, but "
                f"{len(rest)} remain: {listing(rest)}; name the object instead",
                phrase=text, candidates=tuple(e.name for e in rest))
        return (rest[0].name,)
    cands = list(pool) if pool is not None else list(scene.entities)
    kind = "entity"
    if phrase.head is not None:
        if phrase.head in GENERIC:
            role = GENERIC[phrase.head]
            if role is not None:
                cands = [e for e in cands if e.role is Role(role)]
                kind = role
        else:
            cats = vocab.nouns[phrase.head]
            cands = [e for e in cands if e.label.category in cats]
            kind = phrase.head
    elif pool is None and phrase.colors:
        manip = [e for e in cands if e.role is Role.MANIPULATED]
        if any(e.label.color and color_key(e.label.color) in phrase.colors for e in manip):
            cands = manip
    of_kind = list(cands)
    if phrase.colors:
        cands = [e for e in cands
                 if e.label.color is not None and color_key(e.label.color) in phrase.colors]
    if phrase.size is not None and cands:
        labelled = [e for e in cands if e.label.size == phrase.size]
        if labelled:
            cands = labelled
        elif len(cands) > 1 and not any(e.label.size for e in cands):
            cands = _extreme(cands, phrase.size)
        elif len(cands) > 1:
            cands = []
    for ex in phrase.exclude:
        gone = set(resolve(ex, scene, vocab, ctx, plural_ok=True, pool=of_kind))
        cands = [e for e in cands if e.name not in gone]
    if phrase.rank is not None and len(cands) > 1:
        cands = _ranked(cands, phrase, scene, vocab, ctx)
    if phrase.count is not None and len(of_kind) != phrase.count:
        raise EntityReferenceError(
            f"'{text}' speaks of {phrase.count} {kind}s, but the scene has {len(of_kind)}: "
            f"{listing(of_kind)}", phrase=text, candidates=tuple(e.name for e in of_kind))
    if not cands:
        what = f"the {kind}s are" if of_kind and kind != "entity" else "the scene has"
        shown = of_kind if of_kind and kind != "entity" else list(scene.entities)
        raise EntityReferenceError(
            f"'{text}' matches nothing in the scene; {what}: {listing(shown)}; refer to one of "
            "them by colour, size or name", phrase=text)
    if len(cands) > 1 and not (plural_ok and (phrase.plural or phrase.quantified)):
        raise EntityReferenceError(
            f"'{text}' is ambiguous: it matches {len(cands)} entities: {listing(cands)}; "
            f"{_tell_apart(cands, kind)}", phrase=text, candidates=tuple(e.name for e in cands))
    return tuple(e.name for e in cands)


def _ranked(cands: Sequence[Entity], phrase: Phrase, scene: Scene, vocab: Vocabulary,
            ctx: Context) -> list[Entity]:
    """The one candidate a superlative picks (scene poses; the robot's base is the origin)."""
    how, ref = phrase.rank
    if how in ("near", "far"):
        if ref is None:
            origin: tuple[float, ...] = (0.0, 0.0)
        else:
            got = resolve(ref, scene, vocab, ctx)
            origin = scene.get(got[0]).position[:2]
            cands = [e for e in cands if e.name != got[0]]
        keys = [((e.position[0] - origin[0]) ** 2 + (e.position[1] - origin[1]) ** 2) ** 0.5
                for e in cands]
        sign = 1.0 if how == "near" else -1.0
    else:
        axis = 0 if how in ("left", "right") else 1
        keys = [e.position[axis] for e in cands]
        sign = 1.0 if how in ("left", "front") else -1.0
    best = min(sign * k for k in keys)
    hits = [e for e, k in zip(cands, keys) if abs(sign * k - best) < 1e-9]
    return hits if len(hits) == 1 else list(cands)


def _tell_apart(cands: Sequence[Entity], kind: str) -> str:
    """How to say which one is meant: a colour, a size, or the name."""
    noun = kind if kind != "entity" else "one"
    colors = [e.label.color for e in cands]
    if None not in colors and len(set(colors)) == len(colors):
        return f"add a colour (e.g. 'the {colors[0]} {noun}') or use the entity name"
    sizes = {(e.geometry.radius, e.geometry.height) for e in cands}
    if len(cands) == 2 and len(sizes) == 2:
        return f"add a size ('the bigger {noun}' or 'the smaller {noun}') or use the entity name"
    return f"add a colour or a size, or use the entity name ({', '.join(e.name for e in cands)})"


def _extreme(cands: Sequence[Entity], size: str) -> list[Entity]:
    """The one candidate with the largest (or smallest) (footprint radius, height), if unique."""
    key = [(e.geometry.radius, e.geometry.height) for e in cands]
    best = max(key) if size == "large" else min(key)
    hits = [e for e, k in zip(cands, key) if k == best]
    return hits if len(hits) == 1 else list(cands)


__all__ = [
    "COLORS",
    "FILLERS",
    "GENERIC",
    "SIZE_WORDS",
    "SYNONYMS",
    "Context",
    "Phrase",
    "Vocabulary",
    "listing",
    "read_phrase",
    "resolve",
]
