/* auth.h -- access tokens: `Authorization: Bearer TOKEN` against a file of tokens.
 *
 *   struct auth *a = auth_load("/etc/phongd/tokens", err, sizeof err);
 *   if (!auth_check(a, header_value)) ... 401 ...
 *   auth_reload(a, err, sizeof err);   // on SIGHUP; keeps the old tokens on failure
 *   auth_free(a);
 *
 * The file holds one token a line; blank lines and lines starting with '#'
 * are skipped, surrounding spaces and a CR dropped. A token is
 * AUTH_TOKEN_MIN to AUTH_TOKEN_MAX bytes of visible ASCII (RFC 6750's
 * b64token and more): a short token can be guessed, so one under
 * AUTH_TOKEN_MIN refuses the whole file, as do a line longer than
 * AUTH_TOKEN_MAX and a NUL byte anywhere (which a line reader would take for
 * the end of the line, loading a prefix of the token). A file with no token
 * is valid and refuses everyone.
 *
 * Repeated failures (struct auth_limiter): the 401s of each client address
 * are counted per window of AUTH_WINDOW_S seconds from its first failure;
 * once there are `per_minute` of them, auth_limited() says so until the
 * window ends, and the HTTP layer answers 429 without looking at the token,
 * so guessing costs a minute per `per_minute` guesses and address.
 *
 * Comparison is in constant time: every stored token is compared over
 * AUTH_TOKEN_MAX bytes, whatever the presented one holds, so the time tells
 * neither a token's content nor its length (only how many tokens there are).
 *
 * Threads: auth_check may run in any number of threads at once with
 * auth_reload (a read-write lock).
 */
#ifndef PHONGD_AUTH_H
#define PHONGD_AUTH_H

#include <stdbool.h>
#include <stddef.h>

#define AUTH_TOKEN_MAX 256
#define AUTH_TOKEN_MIN 32
#define AUTH_WINDOW_S 60.0

struct auth;

/* Reads the tokens of path. Returns NULL with a one-line message in err
 * (it names the file and the line, never a token) if it cannot be read or
 * a line is not a token. */
struct auth *auth_load(const char *path, char *err, size_t errlen);

/* Reads the file again; on failure returns -1 with err filled and keeps the
 * tokens it had. Returns the number of tokens now held. */
int auth_reload(struct auth *a, char *err, size_t errlen);

/* Is authorization (an Authorization header's value, NULL if absent) a
 * Bearer credential (scheme case-insensitive) holding one of the tokens? */
bool auth_check(struct auth *a, const char *authorization);

/* Frees a; NULL is a no-op. */
void auth_free(struct auth *a);

struct sockaddr;
struct auth_limiter;

/* A limiter of per_minute failures per address; NULL (no limit) when
 * per_minute is 0 or memory runs out. Every call below takes NULL. */
struct auth_limiter *auth_limiter_create(unsigned per_minute);
void auth_limiter_free(struct auth_limiter *l);

/* Is the address over its limit at now (CLOCK_MONOTONIC seconds)? */
bool auth_limited(struct auth_limiter *l, const struct sockaddr *sa, double now);

/* Counts a 401 for the address; returns the seconds its window has left
 * when that failure reached the limit, else 0. */
double auth_failed(struct auth_limiter *l, const struct sockaddr *sa, double now);

/* The seconds left in the address's window (for Retry-After), 0 if none. */
double auth_retry_after(struct auth_limiter *l, const struct sockaddr *sa, double now);

#endif
