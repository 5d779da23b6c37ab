/*  Running untrusted queries and loading untrusted rule files (included by taskgames.pl).

    Both are checked against the allowlist (allowlist.pl) before anything runs. A query runs
    under call_with_time_limit/2 inside the worker process; the Python side also kills the
    worker when it outlasts its limit (kb/isolated.py), since a goal that cannot be caught may
    still be slow to stop. Rule files arrive as text (the Python side reads and checks the
    file), are read term by term (nothing in them is executed), and are added only when every
    clause passed, so a refused file leaves nothing behind.
*/

:- include(allowlist).

:- dynamic rule_pred/2.        % M, Name/Arity defined by rule files in query module M
:- thread_local tg_plain_/1.   % atoms of this query's answers that need no JSON escapes

%   Heads of rule-file clauses that extend the KB: occurs(E) :- ... adds events, and
%   holds_tt(F, I, TL) :- ... adds fluents (holds/3 follows from holds_tt/3).
hook_head(occurs(E), user_occurs(E)).
hook_head(holds_tt(F, I, TL), user_holds_tt(F, I, TL)).

%!  tg_new_module(+M) is det.
%   A fresh query module importing the KB's exported predicates (and nothing internal).
tg_new_module(M) :-
    module_property(tg_kb, exports(Ex)),
    forall(member(PI, Ex), @(import(tg_kb:PI), M)),
    retractall(rules_module(_)),
    retractall(rule_pred(_, _)),
    assertz(rules_module(M)).

% --- rule files -----------------------------------------------------------------------------

%!  tg_load_rules_text(+Name, +Text, +M, -Json) is det.
%   Add the clauses in Text (from the file shown as Name) to query module M; Json is
%   {"ok": true} or {"error": Message, "kind": Kind}.
tg_load_rules_text(Name, Text, M, Json) :-
    catch(( load_rules_text(Name, Text, M), J = json([ok = @(true)]) ), E, error_json(E, J)),
    json_string(J, Json).

load_rules_text(Name, Text, M) :-
    setup_call_cleanup(open_string(Text, S), read_rules(S, Name, M, Clauses), close(S)),
    forall(member(C-L, Clauses), check_head(Name, L, C)),
    findall(PI, ( member(C-_, Clauses), clause_pi(C, PI) ), PIs0),
    sort(PIs0, PIs),
    findall(PI, rule_pred(M, PI), Old),
    append(Old, PIs, Defined),
    forall(member(C-L, Clauses), check_body(M, Defined, Name, L, C)),
    forall(( member(PI, PIs), \+ rule_pred(M, PI) ),
           ( dynamic(M:PI), assertz(rule_pred(M, PI)) )),
    forall(member(C-_, Clauses), add_rule(M, C)).

read_rules(S, Name, M, Clauses) :-
    catch(read_term(S, T0, [module(M), term_position(Pos), syntax_errors(error)]),
          error(syntax_error(What), Where), rule_syntax_error(Name, What, Where)),
    (   T0 == end_of_file
    ->  Clauses = []
    ;   stream_position_data(line_count, Pos, Line),
        rule_term(Name, Line, T0, T),
        Clauses = [T-Line|Rest],
        read_rules(S, Name, M, Rest)
    ).

rule_syntax_error(Name, What, stream(_, Line, LinePos, _)) :- !,
    Col is LinePos + 1,
    format(string(Msg), "~w:~w:~w: syntax error: ~w", [Name, Line, Col, What]),
    throw(error(syntax_error(What), rules_message(Msg))).
rule_syntax_error(Name, What, _) :-
    format(string(Msg), "~w: syntax error: ~w", [Name, What]),
    throw(error(syntax_error(What), rules_message(Msg))).

rule_term(Name, Line, (:- D), _) :- !,
    rules_refused(Name, Line, "directives are not allowed in rule files (got :- ~q); write \c
                               only clauses", [D]).
rule_term(Name, Line, (?- D), _) :- !,
    rules_refused(Name, Line, "queries are not allowed in rule files (got ?- ~q); run them \c
                               with `taskgames query`", [D]).
rule_term(Name, Line, (H --> B), C) :- !,
    (   catch(dcg_translate_rule((H --> B), C), _, fail)
    ->  true
    ;   rules_refused(Name, Line, "the grammar rule ~q cannot be translated", [H --> B])
    ).
rule_term(_, _, T, T).

rules_refused(Name, Line, Fmt, Args0) :-
    shallow(Args0, 12, Args),
    format(string(Why), Fmt, Args),
    format(string(Msg), "~w:~w: ~s", [Name, Line, Why]),
    throw(error(permission_error(load, rule, Why), rules_message(Msg))).

clause_parts(C0, H0, B) :- ( C0 = (H0 :- B) -> true ; H0 = C0, B = true ).

clause_pi(C, N/A) :- clause_parts(C, H0, _), ( hook_head(H0, H) -> true ; H = H0 ),
    functor(H, N, A).

check_head(Name, Line, C) :-
    clause_parts(C, H, _),
    (   var(H) -> rules_refused(Name, Line, "a clause head must not be a variable", [])
    ;   H = Q:_ -> rules_refused(Name, Line, "module-qualified heads such as ~q are not \c
                                              allowed; drop the ~q: prefix", [H, Q])
    ;   \+ callable(H) -> rules_refused(Name, Line, "clause head ~q is not callable", [H])
    ;   hook_head(H, _) -> true
    ;   functor(H, N, A), reserved_pi(H, N/A)
    ->  rules_refused(Name, Line, "~w is a built-in or knowledge base predicate and cannot \c
                                   be redefined; choose another name", [N/A])
    ;   true
    ).

reserved_pi(_, PI) :- allowed_pi(PI), !.
reserved_pi(_, PI) :- meta_arg(PI, _, _), !.
reserved_pi(_, PI) :- refused_why(PI, _), !.
reserved_pi(_, PI) :- module_property(tg_kb, exports(Ex)), memberchk(PI, Ex), !.
reserved_pi(H, _) :- known_elsewhere(H).

check_body(M, Defined, Name, Line, C) :-
    clause_parts(C, H, B),
    catch(allowed_goal(M, Defined, B), E, true),
    (   var(E) -> true
    ;   error_text(E, Why0),
        (   sub_string(Why0, 0, _, _, "refused by the sandbox: ")
        ->  sub_string(Why0, 24, _, 0, Why)
        ;   Why = Why0
        ),
        functor(H, N, A),
        rules_refused(Name, Line, "the rule for ~w is refused: ~s", [N/A, Why])
    ).

add_rule(M, C0) :-
    clause_parts(C0, H0, B),
    (   hook_head(H0, H) -> true ; H = H0 ),
    assertz(M:(H :- B)).

% --- queries --------------------------------------------------------------------------------

%!  tg_query(+Text, +M, +Seconds, +MaxAnswers, +Distinct, +Refs, +MaxChars, -Json) is det.
%   Parse Text as one goal, check it against the allowlist, run it in module M under a time
%   limit, and answer a JSON string: {"answers": [{Var: Value}], "truncated": bool} or
%   {"error": Message, "kind": Kind}. Distinct (true/false) drops repeated answers; Refs
%   (true/false) sends value rows as references (note_rows/6) the caller can fill in.
tg_query(Text, M, Seconds, Max, Distinct, Refs, MaxChars, Json) :-
    catch(call_with_time_limit(Seconds, run_query(Text, M, Max, Distinct, Refs, MaxChars,
                                                  Json0)), E, true),
    (   nonvar(E), E \= tg_too_many(_)
    ->  catch(error_json(E, J), _, J = json([error = "the query failed", kind = error])),
        json_string(J, Json)
    ;   ( nonvar(E) -> E = tg_too_many(Len) ; string_length(Json0, Len) ), Len > MaxChars
    ->  MB is Len / 1.0e6, Lim is MaxChars / 1.0e6,
        format(string(Msg), "the answers take ~1f MB of text, more than the ~1f MB allowed; \c
                             lower the limit or narrow the goal", [MB, Lim]),
        json_string(json([error = Msg, kind = too_many_answers]), Json)
    ;   Json = Json0
    ).

run_query(Text, M, Max, Distinct, Refs, MaxChars, Json) :-
    parse_goal(Text, M, G, Bs0),
    exclude(anonymous, Bs0, Bs),
    findall(PI, rule_pred(M, PI), Defined),
    allowed_goal(M, Defined, G),
    (   Distinct == true -> Goal = distinct(Bs, M:G)
    ;   Refs == true -> unseen_values(G, G, G1), Goal = M:G1
    ;   Goal = M:G
    ),
    (   Refs == true -> b_setval(tg_rows, []) ; true ),
    nb_setval(tg_refs_sent, false),
    retractall(tg_plain_(_)), nb_setval(tg_plain_n, 0),
    with_output_to(string(Json), emit_solutions(Goal, Bs, Max, MaxChars)).

%   unseen_values(+G, +Whole, -G1): G1 is G with each conjunct simulator_value_tt(F, I, TL)
%   whose value (the second argument of F, a variable) occurs nowhere else in the goal Whole
%   made tg_kb:simulator_value_ref(F, I, TL): only the answer shows that value, and with
%   references the caller fills it in from the index, so its rows need not be built here.
%   Only for plain conjunctions (inside a control structure or a meta-call a value may be
%   looked at again) and not with Distinct, which compares the values themselves.
unseen_values((A, B), W, (A1, B1)) :- !, unseen_values(A, W, A1), unseen_values(B, W, B1).
unseen_values(simulator_value_tt(F, I, TL), W, tg_kb:simulator_value_ref(F, I, TL)) :-
    compound(F), compound_name_arity(F, _, 2), arg(2, F, V), var(V),
    occurrences_of_var(V, W, 1), !.
unseen_values(G, _, G).

%   Each answer is written while its bindings are live (not after findall/3 copied them), so
%   that value rows can be recognised by identity (note_rows/6) and sent as references.
%   The text is measured as it grows: answers too large to send stop early with
%   tg_too_many(Chars), before the worker's memory limit would end it.
%   A run of answers of atomic values equal to the one before (a rule proved again: III-C
%   proves pour(mug, pancake_maker) once per poured particle) is sent as its length N, "the
%   same again, N times", and the caller copies the previous answer; "repeats" says whether
%   any was. Each repeat still counts as two characters against MaxChars (what ",0" took),
%   so the limit bounds the answers the caller makes as before.
emit_solutions(Goal, Bs, Max, MaxChars) :-
    answer_keys(Bs, true, Keys, Vals),
    write('{"answers":['),
    State = emit(0, none, 0, 0),
    % emit_answer/4 counts the answers: stop at Max without limit/2's own counter per answer
    (   Max > 0, call(Goal), emit_answer(State, Keys, Vals, MaxChars),
        arg(1, State, C), C >= Max
    ->  true
    ;   true
    ),
    flush_repeats(State),
    check_chars(State, MaxChars),
    arg(1, State, N), arg(4, State, R),
    (   N >= Max -> Trunc = true ; Trunc = false ),
    (   R > 0 -> Repeats = true ; Repeats = false ),
    (   nb_current(tg_refs_sent, true) -> Sent = true ; Sent = false ),
    format('],"truncated":~w,"refs":~w,"repeats":~w}', [Trunc, Sent, Repeats]).

%   emit(Count, Prev, Run, Repeats): answers so far, the atomic values of the last answer
%   written (or none), repeats of it not yet written, and all repeats so far. A named
%   predicate, not a conjunction in forall/2: a control structure called as a goal is
%   compiled again for every answer.
emit_answer(State, Keys, Vals, MaxChars) :-
    arg(1, State, C), C1 is C + 1, nb_setarg(1, State, C1),
    (   arg(2, State, Prev), Prev == Vals
    ->  arg(3, State, R), R1 is R + 1, nb_setarg(3, State, R1),
        % a repeat counts as the two characters it used to take: measured every 4096th
        ( R1 /\ 4095 =:= 0 -> check_chars(State, MaxChars) ; true )
    ;   flush_repeats(State),
        ( C > 0 -> write(',') ; true ),
        emit_values(Keys, Vals),
        ( maplist(atomic, Vals) -> nb_setarg(2, State, Vals) ; nb_setarg(2, State, none) ),
        check_chars(State, MaxChars)
    ).

flush_repeats(State) :-
    arg(3, State, R),
    (   R > 0
    ->  format(',~d', [R]), nb_setarg(3, State, 0),
        arg(4, State, R0), R1 is R0 + R, nb_setarg(4, State, R1)
    ;   true
    ).

check_chars(State, MaxChars) :-
    character_count(current_output, Chars0),
    arg(3, State, R), arg(4, State, R0),
    Chars is Chars0 + 2 * (R + R0),
    ( Chars > MaxChars -> throw(tg_too_many(Chars)) ; true ).

%   One goal: text after the first full stop is an error, not silently dropped.
parse_goal(Text, M, G, Bs) :-
    setup_call_cleanup(
        open_string(Text, S),
        ( catch(read_term(S, G, [variable_names(Bs), module(M), syntax_errors(error)]),
                error(syntax_error(What), stream(_, _, _, Pos)),
                throw(error(syntax_error(What), string(Text, Pos)))),
          stream_property(S, position(P)), stream_position_data(char_count, P, After) ),
        close(S)),
    (   G == end_of_file -> throw(error(syntax_error(empty_query), string(Text, 0))) ; true ),
    sub_string(Text, After, _, 0, Rest),
    split_string(Rest, "", " \t\r\n", [Tail]),
    (   Tail == "" -> true
    ;   throw(error(syntax_error(one_goal_per_query), string(Text, After)))
    ).

%   JSON written straight from the answers (json_write/3 on a converted term is several
%   times slower for long lists of numbers).
%   The JSON text before each value ('{"X":', ',"Y":') is made once per query.
answer_keys([], First, ['{}'], []) :- First == true, !.
answer_keys([], _, ['}'], []).
answer_keys([N=V|Bs], First, [K|Ks], [V|Vs]) :-
    with_output_to(string(Q), emit_string(N)),
    ( First == true -> P = "{" ; P = "," ),
    atomic_list_concat([P, Q, ':'], K),
    answer_keys(Bs, false, Ks, Vs).

emit_values([K], []) :- !, write(K).
emit_values([K|Ks], [V|Vs]) :- write(K), emit(V), emit_values(Ks, Vs).
emit_pair(N=V) :- emit_string(N), write(':'), emit(V).

emit_list([], _).
emit_list([X|Xs], P) :- call(P, X), emit_rest(Xs, P).
emit_rest([], _).
emit_rest([X|Xs], P) :- write(','), call(P, X), emit_rest(Xs, P).

emit(V) :- var(V), !, write(null).
emit(V) :- compound(V), rows_ref(V, Fn, TL, Obj, K0, K1), !,
    write('{"$tg_rows":['), emit_string(Fn), write(','), emit_string(TL), write(','),
    emit_string(Obj), format(',~w,~w]}', [K0, K1]),
    nb_setval(tg_refs_sent, true).   % the caller fills rows in only when some were sent
emit(V) :- number(V), !,
    (   float(V), ( V =\= V ; abs(V) =:= inf ) -> write(null) ; write(V) ).
emit([]) :- !, write('[]').
emit(null) :- !, write(null).
emit(V) :- atom(V), !, emit_string(V).
emit(V) :- string(V), !, emit_string(V).
emit(V) :- is_list(V), V = [_|_], maplist(key_value, V), !,
    write('{'), emit_list(V, emit_pair), write('}').
emit(V) :- numeric_tree(V), !, write(V).   % one C call: Prolog's list syntax is JSON here
emit(V) :- is_list(V), !, write('['), emit_list(V, emit), write(']').
emit(V) :- term_string(V, S, [quoted(true), max_depth(50)]), emit_string(S).

%   Text without quote, backslash or control characters is written as it is; the rest goes
%   through json_write/2. (Not split_string/4 with these as separators: it stops at a NUL in
%   the separator text, and a raw newline once slipped into the JSON that way.)
%   Answers repeat the same atoms (III-C: 16,080 times mug and pancake_maker), so an atom
%   found plain is remembered for the rest of the query (at most 100,000 of them): a lookup
%   is several times faster than walking its codes again.
emit_string(A) :- atom(A), tg_plain_(A), !, format('"~a"', [A]).
emit_string(A) :- atom(A), atom_codes(A, Cs), json_plain(Cs), !,
    remember_plain(A), format('"~a"', [A]).
emit_string(A) :- atom_string(A, S), json_write(current_output, S).

remember_plain(A) :-
    (   nb_current(tg_plain_n, N), N < 100000
    ->  N1 is N + 1, nb_setval(tg_plain_n, N1), assertz(tg_plain_(A))
    ;   true
    ).

json_plain([]).
json_plain([C|Cs]) :- C >= 32, C =\= 0'", C =\= 0'\\, json_plain(Cs).

key_value(K=_) :- atom(K).

rows_ref(V, Fn, TL, Obj, K0, K1) :-
    nb_current(tg_rows, L), member(r(V2, Fn, TL, Obj, K0, K1), L), same_term(V, V2), !.

%   A non-empty list whose elements are finite numbers or such lists (positions, rows, ...).
numeric_tree([X|Xs]) :- numeric_item(X), numeric_items(Xs).
numeric_items([]).
numeric_items([X|Xs]) :- numeric_item(X), numeric_items(Xs).
numeric_item(X) :- number(X), !, ( float(X) -> X =:= X, abs(X) =\= inf ; true ).
numeric_item(X) :- nonvar(X), numeric_tree(X).

anonymous(Name=_) :- sub_atom(Name, 0, 1, _, '_').

json_string(J, S) :- with_output_to(string(S), json_write(current_output, J, [width(0)])).

% --- errors ---------------------------------------------------------------------------------

error_json(E0, json([error=Msg, kind=Kind])) :-
    shallow(E0, 16, E), error_kind(E, Kind), error_text(E, Msg).

%!  shallow(+Term, +Depth, -Copy) is det.
%   Term cut off below Depth (and after 20 arguments) as '...': messages print user terms,
%   and printing a term nested 100,000 deep overflows the C stack.
shallow(T, _, T) :- \+ compound(T), !.
shallow(_, 0, '...') :- !.
shallow(T, D, S) :-
    D1 is D - 1,
    compound_name_arguments(T, N, As0),
    length(As0, L),
    (   L > 20 -> length(As1, 20), append(As1, _, As0), append(As1, ['...'], As) ; As = As0 ),
    maplist([A, B]>>shallow(A, D1, B), As, Bs),
    compound_name_arguments(S, N, Bs).

error_kind(time_limit_exceeded, timeout) :- !.
error_kind(error(syntax_error(_), _), syntax) :- !.
error_kind(error(_, C), rules) :- nonvar(C), C = rules_message(_), !.
error_kind(error(resource_error(_), _), memory) :- !.
error_kind(error(permission_error(call, sandboxed, _), _), sandbox) :- !.
error_kind(error(instantiation_error, C), sandbox) :- nonvar(C), C = allowlist(_), !.
error_kind(error(existence_error(procedure, _), _), unknown_predicate) :- !.
error_kind(error(permission_error(modify, static_procedure, _), _), sandbox) :- !.
error_kind(error(instantiation_error, _), instantiation) :- !.
error_kind(error(type_error(_, _), _), type) :- !.
error_kind(error(domain_error(_, _), _), domain) :- !.
error_kind(_, error).

error_text(time_limit_exceeded, "the query exceeded its time limit; bind the timeline or \c
                                 the objects to narrow it, or raise the timeout") :- !.
error_text(error(_, C), Msg) :- nonvar(C), C = rules_message(Msg), !.
error_text(error(syntax_error(one_goal_per_query), string(_, Pos)), Msg) :- !,
    format(string(Msg), "syntax error: one goal per query, but there is more text after the \c
                         full stop at character ~w; join goals with ',' instead", [Pos]).
error_text(error(syntax_error(empty_query), _), "syntax error: the query is empty; give a \c
                                                 goal such as timeline(TL)") :- !.
error_text(error(syntax_error(What), string(S, Pos)), Msg) :- !,
    string_length(S, Len), P is min(Pos, Len),
    sub_string(S, 0, P, _, Before), sub_string(S, P, _, 0, After0),
    ( sub_string(After0, _, 2, 0, " .") -> sub_string(After0, 0, _, 2, After) ; After = After0 ),
    format(string(Msg), "syntax error: ~w at character ~w: ~s<here>~s", [What, P, Before,
                                                                       After]).
error_text(error(syntax_error(What), _), Msg) :- !,
    format(string(Msg), "syntax error: ~w", [What]).
error_text(error(resource_error(R), _), Msg) :- !,
    current_prolog_flag(stack_limit, Lim), MB is Lim // 1048576,
    format(string(Msg), "the query ran out of memory (~w; each query may use ~w MB); narrow \c
                         it by binding the timeline or the objects", [R, MB]).
error_text(error(permission_error(call, sandboxed, M:G), _), Msg) :- !,
    format(string(Msg), "refused by the sandbox: module-qualified goals such as ~q are not \c
                         allowed in queries; call the knowledge base's predicates directly",
           [M:G]).
error_text(error(permission_error(call, sandboxed, PI), C), Msg) :-
    nonvar(C), C = allowlist(Why), string(Why), !,
    format(string(Msg), "refused by the sandbox: ~q is not allowed in queries: ~s", [PI, Why]).
error_text(error(permission_error(call, sandboxed, PI), _), Msg) :- !,
    format(string(Msg), "refused by the sandbox: ~q is not on the allowlist of queries (the \c
                         knowledge base's predicates, arithmetic, comparison, lists, strings, \c
                         findall/aggregate_all and the interval relations; the operating \c
                         system, files, the network and output are off limits; \c
                         docs/timelines.md)", [PI]).
error_text(error(instantiation_error, C), Msg) :- nonvar(C), C = allowlist(G), !,
    format(string(Msg), "refused by the sandbox: cannot tell which predicate ~q calls (a goal \c
                         built at run time); write the goal out", [G]).
error_text(error(permission_error(modify, static_procedure, PI), _), Msg) :- !,
    format(string(Msg), "refused by the sandbox: ~q belongs to the knowledge base and cannot \c
                         be changed", [PI]).
error_text(error(existence_error(procedure, PI0), _), Msg) :- !,
    strip_module(PI0, _, PI1),
    (   PI1 = N/A -> PI = N/A ; callable(PI1) -> functor(PI1, N, A), PI = N/A ; PI = PI1 ),
    format(string(Msg), "unknown predicate ~q; the knowledge base defines holds/3, \c
                         holds_tt/3, simulator_value/3, simulator_value_tt/3, occurs/1-3, \c
                         the interval relations ... (docs/timelines.md)", [PI]).
%   Other errors of built-ins, translated without their context (which may hold user terms).
error_text(error(Formal, _), Msg) :-
    catch(( '$messages':translate_message(error(Formal, _), Lines, []),
            with_output_to(string(Msg0), print_message_lines(current_output, '', Lines)) ),
          _, fail), !,
    normalize_space(string(Msg), Msg0).
error_text(E, Msg) :- format(string(Msg), "~q", [E]).
