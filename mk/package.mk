# mk/package.mk -- installing phongd as a Debian admin expects: man pages,
# `make install` to FHS places, and the Debian package built from them.
#
#   make man            $(B)/man/phongd.8, phong.1, phongd-tiles.1 (scdoc)
#   make install        programs, man pages, unit, /etc/phongd/phongd.conf, docs
#   make deb            build/phongd_<version>-1_<arch>.deb (tools/deb-build)
#   make test-package   tests/package/deb-run: the package built, lintian,
#                       its contents, the unpacked daemon against the README,
#                       dpkg -i, an upgrade and a purge
#
# debian/rules calls `make all man` and `make install` with PREFIX=/usr
# SYSCONFDIR=/etc UNITDIR=/lib/systemd/system, so the package holds what
# `make install` installs and nothing else.

MANDIR      ?= $(PREFIX)/share/man
SYSCONFDIR  ?= $(PREFIX)/etc
UNITDIR     ?= $(PREFIX)/lib/systemd/system
DOCDIR      ?= $(PREFIX)/share/doc/phongd

# The man pages' sources are scdoc (docs/man/*.scd); the build makes the roff.
MAN_PAGES := $(B)/man/phongd.8 $(B)/man/phong.1 $(B)/man/phongd-tiles.1
$(B)/man/%: docs/man/%.scd | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	scdoc < $< > $@.tmp && mv $@.tmp $@

# The man-page test (tests/package/man.sh, in make test) reads them.
TEST_EXTRA += $(MAN_PAGES)

.PHONY: man install deb test-package
man: $(MAN_PAGES)

# The unit runs /usr/bin/phongd; any other BINDIR is written into it.
install: $(PROGRAMS) $(MAN_PAGES)
	install -d $(DESTDIR)$(BINDIR) $(DESTDIR)$(MANDIR)/man1 $(DESTDIR)$(MANDIR)/man8 \
	    $(DESTDIR)$(SYSCONFDIR)/phongd $(DESTDIR)$(UNITDIR) $(DESTDIR)$(DOCDIR)
	install -m 0755 $(PROGRAMS) $(DESTDIR)$(BINDIR)/
	install -m 0644 $(filter %.1,$(MAN_PAGES)) $(DESTDIR)$(MANDIR)/man1/
	install -m 0644 $(filter %.8,$(MAN_PAGES)) $(DESTDIR)$(MANDIR)/man8/
	install -m 0644 deploy/phongd.conf $(DESTDIR)$(SYSCONFDIR)/phongd/phongd.conf
	sed -e 's#/usr/bin/phongd#$(BINDIR)/phongd#' -e 's#/etc/phongd/#$(SYSCONFDIR)/phongd/#g' \
	    deploy/phongd.service > $(DESTDIR)$(UNITDIR)/phongd.service
	chmod 0644 $(DESTDIR)$(UNITDIR)/phongd.service
	install -m 0644 api/scene-v1.1.md api/openapi.yaml api/CHOICES.md $(DESTDIR)$(DOCDIR)/

deb: | $(DEPS_STAMP)
	tools/deb-build build

test-package: | $(DEPS_STAMP)
	@B=$(B) sh tests/package/deb-run
