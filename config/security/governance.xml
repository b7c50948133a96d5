<?xml version="1.0" encoding="UTF-8"?>
<!-- Domain governance for the feeding graph: SROS2's default governance
     (sros2/policy/defaults/dds/governance.xml), for domain ids 0-232, except
     data_protection_kind: NONE instead of ENCRYPT. The metadata protection (ENCRYPT)
     already encrypts and signs each whole submessage, payload included. RustDDS 0.15.1
     encrypts the payload per 256-byte fragment and its readers then refuse every
     DATA_FRAG (a 300-byte encoded fragment "exceeds fragmentSize=256"), so with
     data ENCRYPT no message larger than one datagram (images, RGB-D frames) arrives.
     scripts/make_keystore.sh copies this to KEYSTORE/enclaves/governance.xml and
     signs it with the permissions CA (governance.p7s). Every element below is
     required by RustDDS's parser (no defaults), see config/security/README.md. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
    <domain_access_rules>
        <domain_rule>
            <domains>
                <id_range>
                    <min>0</min>
                    <max>232</max>
                </id_range>
            </domains>
            <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
            <enable_join_access_control>true</enable_join_access_control>
            <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
            <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
            <rtps_protection_kind>SIGN</rtps_protection_kind>
            <topic_access_rules>
                <topic_rule>
                    <topic_expression>*</topic_expression>
                    <enable_discovery_protection>true</enable_discovery_protection>
                    <enable_liveliness_protection>true</enable_liveliness_protection>
                    <enable_read_access_control>true</enable_read_access_control>
                    <enable_write_access_control>true</enable_write_access_control>
                    <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
                    <data_protection_kind>NONE</data_protection_kind>
                </topic_rule>
            </topic_access_rules>
        </domain_rule>
    </domain_access_rules>
</dds>
